"""The config of a study: its structured schema (:mod:`.schema`), the one validation pass
that reports every problem as one line (:mod:`.validate`), and what Hydra says of the
running job (:mod:`.hydra_context`). Imports nothing else of :mod:`tbexp.experiment`."""
