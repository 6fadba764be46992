"""Analyzer plugins: protocol, discovery (entry points) and the pipeline."""

from .base import (
    Analyzer,
    AnalyzerError,
    AnalyzerResult,
    FigureRequest,
    Metric,
    NoParams,
    analyzer,
    declared_metrics,
    validate_params,
)
from .pipeline import DEFAULT_ANALYZERS, Analysis, AnalysisPlan, analyze, metric_key
from .registry import GROUP, Registry, available_analyzers, get_analyzer, load_analyzers, registry

__all__ = [
    "Analyzer",
    "AnalyzerError",
    "AnalyzerResult",
    "FigureRequest",
    "Metric",
    "NoParams",
    "analyzer",
    "declared_metrics",
    "validate_params",
    "DEFAULT_ANALYZERS",
    "Analysis",
    "AnalysisPlan",
    "analyze",
    "metric_key",
    "GROUP",
    "Registry",
    "available_analyzers",
    "get_analyzer",
    "load_analyzers",
    "registry",
]
