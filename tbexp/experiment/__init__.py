"""The experiment framework: configs, runner, results, Hydra callbacks (the edge, not the science)."""
