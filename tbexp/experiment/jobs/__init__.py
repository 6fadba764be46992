"""The Hydra edge: one job of ``tbexp`` (:mod:`.job`), what it logs (:mod:`.joblog`), the
multirun's callback (:mod:`.callbacks`) and its up-front validation (:mod:`.sweep`), the
figure process (:mod:`.figure_process`) and the batch schedulers (:mod:`.scheduler`).
Imports the run core, the config and the cache; nothing of :mod:`tbexp.experiment` imports it."""
