"""The paper's figures and numbers: the studies, the science on their records, the table.

The command ``tbexp paper`` (:mod:`tbexp.cli.commands.paper`) reproduces them from scratch:

    tbexp paper [--runs-dir runs] [--out runs/paper] [--repeats 8] [--quick] [--case3 case3] [--workers 1] [--force]

Runs the three cases through the framework (``prepare``/``run_study``: eight simulated
repeats per paper angle with scatter and camera noise, plus the noise-free model curve),
Case 1 at the Case 3 angles (the "same angle" comparison), the harmonic analysis near
1e-2 J kg⁻¹ m⁻², the identification of a noisy 6° record validated on 15°, and the
restitution from a noisy Case 2 record. Writes ``<out>/figures/*.png``,
``<out>/results.md`` (the side-by-side table), ``results.json``, ``results.csv``, and one
MLflow run (experiment ``tbexp-paper-figures``, in the study's store
``sqlite:///<runs-dir>/mlflow.db`` unless ``MLFLOW_TRACKING_URI`` is set) with every figure and the table; prints the table.

Modules: :mod:`.studies` (the framework's studies and noise-free runs), :mod:`.numbers`
(pure science on records and models: :func:`at_energy`, :func:`case3_claims`,
:func:`ambiguities`, …), :mod:`.table` (the side-by-side table); the command (figures, files, the MLflow run)
is :mod:`tbexp.cli.commands.paper`.

References
----------
Mojahed, Tsakmakidis, Bergman & Vakakis: Figs. 3, 4; Extended Data Figs. 1–4, 6; appendix
A1 (Case 2: Δω 0.22 rad/s, Δt 2.4 s, mean decay rate 0.24 1/s at ~1e-2; Case 3: Δt 15.6 s,
0.18 1/s), A4 (normalisation 1.75, R² 0.9967, r ≈ 0.6).
"""

from .numbers import (
    FIG3_ANGLES,
    FRICTION_LIMIT,
    REFERENCE_ENERGY,
    AtEnergy,
    Case3Claim,
    ambiguities,
    at_energy,
    case3_claims,
    harmonic_analysis,
    identification,
    restitution,
    wavelet_and_ridge,
)
from .studies import compose_case, noise_free, run_cases
from .table import TABLE_COLS, claims_text, comparison_table

__all__ = [
    "FIG3_ANGLES",
    "FRICTION_LIMIT",
    "REFERENCE_ENERGY",
    "TABLE_COLS",
    "AtEnergy",
    "Case3Claim",
    "ambiguities",
    "at_energy",
    "case3_claims",
    "claims_text",
    "comparison_table",
    "compose_case",
    "harmonic_analysis",
    "identification",
    "noise_free",
    "restitution",
    "run_cases",
    "wavelet_and_ridge",
]
