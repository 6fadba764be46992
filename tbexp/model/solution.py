"""What a solver returns: a small frozen dataclass instead of a bare tuple."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

import numpy as np

from ..record import Energies, Event

__all__ = ["Solution"]


@dataclass(frozen=True, eq=False)
class Solution:
    """The solution of the pendulum model on a uniform sample grid.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times (s), ``t_k = k / rate``.
    theta, omega, alpha : numpy.ndarray
        Angle (rad), angular velocity (rad/s) and angular acceleration (rad/s²) at ``t``.
    events : tuple of Event
        The events of the non-smooth motion up to the record's end, in time order.
    energies : Energies
        The energy bookkeeping at every sample.
    solver : str
        Which solver made it: ``"exact"``, ``"fast"`` or ``"dop853"``.
    info : Mapping[str, Any]
        Solver diagnostics (steps, tabulation spacing and error of the fast path…).

    Notes
    -----
    For code written against the former 6-tuple, a Solution still unpacks as
    ``t, theta, omega, alpha, events, energies = solution`` and indexes as ``solution[1]``.

    Examples
    --------
    >>> import math
    >>> from tbexp.model import case_model, solve_exact
    >>> sol = solve_exact(case_model("case1"), math.radians(15.0), duration=2.0)
    >>> sol.solver, sol.theta.shape
    ('exact', (481,))
    >>> t, theta, omega, alpha, events, energies = sol
    >>> bool(theta[0] == sol.theta[0])
    True
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    events: tuple[Event, ...]
    energies: Energies
    solver: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    def _tuple(self) -> tuple[Any, ...]:
        return (self.t, self.theta, self.omega, self.alpha, self.events, self.energies)

    def __iter__(self) -> Iterator[Any]:
        return iter(self._tuple())

    def __getitem__(self, i: int) -> Any:
        return self._tuple()[i]

    def __len__(self) -> int:
        return 6
