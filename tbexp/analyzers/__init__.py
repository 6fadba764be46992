"""Analyzer plugins: protocol, discovery (entry points) and the pipeline."""

from .base import Analyzer, AnalyzerError, AnalyzerResult, NoParams, analyzer, validate_params
from .pipeline import DEFAULT_ANALYZERS, Analysis, AnalysisPlan, analyze
from .registry import GROUP, available_analyzers, get_analyzer, load_analyzers

__all__ = [
    "Analyzer",
    "AnalyzerError",
    "AnalyzerResult",
    "NoParams",
    "analyzer",
    "validate_params",
    "DEFAULT_ANALYZERS",
    "Analysis",
    "AnalysisPlan",
    "analyze",
    "GROUP",
    "available_analyzers",
    "get_analyzer",
    "load_analyzers",
]
