"""System identification of the pendulum model (paper eq. 5 and 6, appendix A4).

- :func:`identify` — ω0, λ, μ (and an optional angle offset) from a measured θ(t);
- :func:`goodness_of_fit` — R² of θ(t) of identified parameters on another record;
- :func:`restitution_from_impacts` — r per impact of a Case 2 record (eq. 6);
- :func:`fit_restitution` — r (and the barrier angle) by least squares of the full response;
- :func:`case_config`, :func:`case_yaml` — the identified values as a case config.

Modules: ``fit`` (the least squares), ``guess`` (its starting point), ``goodness``,
``export`` (case config), ``restitution``/``restitution_fit`` (eq. 6), ``response`` (the
model's θ(t) and shared helpers), ``figures``; the command ``tbexp identify`` is
:mod:`tbexp.cli.commands.identify`.
"""

import sys
import types

from .export import case_config, case_yaml
from .fit import Identification, identify
from .goodness import GoodnessOfFit, goodness_of_fit
from .guess import InitialGuess, initial_guess
from .restitution import Impact, Restitution, restitution_from_impacts
from .restitution_fit import RestitutionFit, fit_restitution

__all__ = [
    "GoodnessOfFit",
    "Identification",
    "Impact",
    "InitialGuess",
    "Restitution",
    "RestitutionFit",
    "case_config",
    "case_yaml",
    "fit_restitution",
    "goodness_of_fit",
    "identify",
    "initial_guess",
    "restitution_from_impacts",
]


class _Package(types.ModuleType):
    """This package, callable as :func:`identify`.

    ``tbexp.identify`` is the function (``tbexp.identify(record)``), but importing this
    subpackage binds the name ``identify`` of ``tbexp`` to the subpackage itself; calling
    it still identifies.
    """

    def __call__(self, *args, **kwargs):
        return identify(*args, **kwargs)


sys.modules[__name__].__class__ = _Package
