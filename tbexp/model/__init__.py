"""The physical model of the pendulum and its solvers (pure: numpy in, numpy out)."""

from .forces import (
    CoulombFriction,
    DipoleMagnets,
    GaussianHill,
    InverseCubeMagnets,
    LinearStiffness,
    PendulumStiffness,
    ViscousDamping,
)
from .pendulum import Barrier, PendulumModel
from .cases import case_model, load_case
from .exact import solve_exact
from .general import solve_general
from .fast import solve_fast
from .solution import Solution, SolverOptions
from .simulate import simulate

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
