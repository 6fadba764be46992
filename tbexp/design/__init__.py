"""Inverse design of the T-B product: objectives, the Optuna sweeper and its reporting.

``tbexp -m +experiment=optimize_case3`` runs an Optuna study through Hydra
(``hydra/sweeper=tbexp_optuna``); see docs/design.md.
"""

from .objective import ObjectiveSpec, objective_from_job, objective_values, product_at_energy

__all__ = ["ObjectiveSpec", "objective_from_job", "objective_values", "product_at_energy"]
