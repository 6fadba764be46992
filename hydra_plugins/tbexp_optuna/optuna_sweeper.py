"""The Hydra plugin class (Hydra instantiates sweepers only from the hydra_plugins package).

The implementation is :class:`tbexp.design.sweeper.OptunaSweeperImpl`.
"""

from tbexp.design.sweeper import OptunaSweeperImpl


class TbexpOptunaSweeper(OptunaSweeperImpl):
    """Optuna sweeper on current Optuna with a resumable RDB study (see tbexp.design.sweeper)."""
