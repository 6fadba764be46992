"""tbexp's Optuna sweeper for Hydra (``hydra/sweeper=tbexp_optuna``); see tbexp.design.sweeper."""
