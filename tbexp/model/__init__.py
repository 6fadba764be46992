"""The physical model of the pendulum and its solvers (pure: numpy in, numpy out)."""

from .cases import case_model, load_case
from .exact import solve_exact
from .fast import solve_fast
from .forces import (
    CoulombFriction,
    DipoleMagnets,
    GaussianHill,
    InverseCubeMagnets,
    LinearStiffness,
    PendulumStiffness,
    ViscousDamping,
)
from .general import solve_general
from .pendulum import Barrier, PendulumModel
from .simulate import simulate
from .solution import Solution, SolverOptions

__all__ = [
    "Barrier",
    "CoulombFriction",
    "DipoleMagnets",
    "GaussianHill",
    "InverseCubeMagnets",
    "LinearStiffness",
    "PendulumModel",
    "PendulumStiffness",
    "Solution",
    "SolverOptions",
    "ViscousDamping",
    "case_model",
    "load_case",
    "simulate",
    "solve_exact",
    "solve_fast",
    "solve_general",
]
