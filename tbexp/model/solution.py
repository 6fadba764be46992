"""What a solver takes and returns: the options every solver shares, and its solution."""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from ..record import Energies, Event
from .forces import _check_fields, _integer

__all__ = ["Solution", "SolverOptions", "sample_times", "solver_keywords"]

_F = TypeVar("_F", bound=Callable[..., Any])


def sample_times(duration: float, rate: float) -> np.ndarray:
    """The uniform sample grid t_k = k / rate, k = 0 … ⌊duration · rate⌋ (never past ``duration``).

    A tolerance of 1e-9 samples absorbs rounding in ``duration · rate`` (120 s at 240 Hz
    gives 28 801 samples).

    Examples
    --------
    >>> sample_times(120.0, 240.0).size
    28801
    """
    n = int(math.floor(duration * rate + 1e-9)) + 1
    return np.arange(n) / rate


@dataclass(frozen=True)
class SolverOptions:
    """The keyword options every solver takes, with their defaults, validated.

    :func:`~tbexp.model.exact.solve_exact`, :func:`~tbexp.model.general.solve_general` and
    :func:`~tbexp.model.fast.solve_fast` take these fields as keyword arguments
    (``**options``) and read them through :meth:`from_keywords`.

    Attributes
    ----------
    duration, rate : float
        Record length (s) and sampling rate (Hz); samples at t = k / rate, k = 0 … duration·rate
        (:func:`sample_times`).
    omega_init : float
        Initial angular velocity (rad/s); 0 for a release from rest.
    max_events : int
        Guard against runaway event sequences: a clear RuntimeError beyond it.
    rtol, atol : float
        DOP853's relative and absolute tolerances (the integrating solvers only; the exact
        solver has none and does not take them).

    Examples
    --------
    >>> opts = SolverOptions(duration=10.0)
    >>> opts.rate, opts.times()[0].size
    (240.0, 2401)
    >>> SolverOptions.from_keywords("solve_exact", {"rtol": 1e-9}, tolerances=False)
    Traceback (most recent call last):
    ...
    TypeError: solve_exact() got an unexpected keyword argument 'rtol'
    """

    duration: float = 120.0
    rate: float = 240.0
    omega_init: float = 0.0
    max_events: int = 100_000
    rtol: float = 1e-11
    atol: float = 1e-13

    def __post_init__(self) -> None:
        _check_fields(self, positive=("duration", "rate", "rtol", "atol"), finite=("omega_init",))
        _integer("max_events", self.max_events)

    @classmethod
    def from_keywords(cls, solver: str, options: Mapping[str, Any], *, tolerances: bool = True) -> SolverOptions:
        """The options a solver was called with (``**options``), checked as its keywords.

        Parameters
        ----------
        solver : str
            The solver's name, for the error (as Python names a function in a TypeError).
        options : Mapping[str, Any]
            The keyword arguments, a subset of the fields; the others keep their defaults.
        tolerances : bool
            Whether ``rtol`` and ``atol`` are accepted.

        Returns
        -------
        SolverOptions
        """
        allowed = {f.name for f in dataclasses.fields(cls)} - (set() if tolerances else {"rtol", "atol"})
        for key in options:
            if key not in allowed:
                raise TypeError(f"{solver}() got an unexpected keyword argument {key!r}")
        return cls(**options)

    def times(self) -> tuple[np.ndarray, float]:
        """The sample grid and the record's end (its last sample or ``duration``, the later).

        Returns
        -------
        tuple[numpy.ndarray, float]
        """
        ts = sample_times(self.duration, self.rate)
        return ts, max(float(self.duration), float(ts[-1]))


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

    @classmethod
    def from_motion(
        cls,
        t: np.ndarray,
        theta: np.ndarray,
        omega: np.ndarray,
        alpha: np.ndarray,
        events: Iterable[Event],
        *,
        potential: np.ndarray,
        dissipated: tuple[np.ndarray, np.ndarray, np.ndarray],
        solver: str,
        info: Mapping[str, Any] | None = None,
    ) -> Solution:
        """A solver's samples with their energy bookkeeping (the kinetic energy ½θ'² from ``omega``).

        Parameters
        ----------
        t, theta, omega, alpha : numpy.ndarray
            As the attributes.
        events : iterable of Event
            The events, in time order.
        potential : numpy.ndarray
            V(θ) at the samples.
        dissipated : tuple of numpy.ndarray
            The viscous, friction and impact dissipation so far at the samples.
        solver : str
            Which solver made it.
        info : Mapping[str, Any] or None
            Solver diagnostics.

        Returns
        -------
        Solution
        """
        viscous, friction, impact = dissipated
        energies = Energies(kinetic=0.5 * omega * omega, potential=potential, viscous=viscous, friction=friction,
                            impact=impact)
        return cls(t, theta, omega, alpha, tuple(events), energies, solver=solver, info=dict(info or {}))

    def _tuple(self) -> tuple[Any, ...]:
        return (self.t, self.theta, self.omega, self.alpha, self.events, self.energies)

    def __iter__(self) -> Iterator[Any]:
        return iter(self._tuple())

    def __getitem__(self, i: int) -> Any:
        return self._tuple()[i]

    def __len__(self) -> int:
        return 6


def solver_keywords(*, tolerances: bool = True) -> Callable[[_F], _F]:
    """Show a solver's ``**options`` as the :class:`SolverOptions` keywords they stand for.

    The solvers read their options through :meth:`SolverOptions.from_keywords`, so they are
    written once; this decorator gives ``help()``, ``inspect.signature`` and editors the
    keyword-only parameters with their defaults, as if each solver spelled them out.

    Parameters
    ----------
    tolerances : bool, default True
        Whether ``rtol`` and ``atol`` are among them (not for the exact solver).

    Returns
    -------
    Callable
        The decorator; it sets the function's ``__signature__`` and returns it unchanged.

    Examples
    --------
    >>> @solver_keywords(tolerances=False)
    ... def solve(model, theta0, **options):
    ...     return SolverOptions.from_keywords("solve", options, tolerances=False)
    >>> list(inspect.signature(solve).parameters)
    ['model', 'theta0', 'duration', 'rate', 'omega_init', 'max_events']
    >>> inspect.signature(solve).parameters["rate"].default
    240.0
    """

    def decorate(func: _F) -> _F:
        sig = inspect.signature(func)
        params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        for f in dataclasses.fields(SolverOptions):
            if tolerances or f.name not in ("rtol", "atol"):
                params.append(inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default,
                                                annotation=f.type))
        func.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]
        return func

    return decorate
