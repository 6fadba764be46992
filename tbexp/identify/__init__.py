"""System identification of the pendulum model (paper eq. 5 and 6, appendix A4).

- :func:`identify` — ω0, λ, μ (and an optional angle offset) from a measured θ(t);
- :func:`validate` — R² of θ(t) of identified parameters on another record;
- :func:`restitution_from_impacts` — r per impact of a Case 2 record (eq. 6);
- :func:`fit_restitution` — r (and the barrier angle) by least squares of the full response.
"""

from .fit import (
    Identification,
    InitialGuess,
    Validation,
    case_config,
    case_yaml,
    identify,
    initial_guess,
    validate,
)
from .restitution import Impact, Restitution, RestitutionFit, fit_restitution, restitution_from_impacts

__all__ = [
    "Identification",
    "Impact",
    "InitialGuess",
    "Restitution",
    "RestitutionFit",
    "Validation",
    "case_config",
    "case_yaml",
    "fit_restitution",
    "identify",
    "initial_guess",
    "restitution_from_impacts",
    "validate",
]
