# Simulated tests: the exact event-driven solver (Cases 1, 2) or the general one (Case 3),
# with realistic repeat-to-repeat variation from the seed.
#
# Every key, its default and what it means is stated once, in tbexp.sources.params.SimulatedParams
# (the schema node below is generated from it, and every key is checked against it); this
# file states none of them. `tbexp source=simulated --cfg job` prints them all. Keys:
#   duration, settle, rate, solver, noise.*, differentiate, render, cutoff, order, options.*
# Override on the command line, e.g. `tbexp source=simulated source.duration=120`.
defaults:
  - /schema/source@_here_: simulated   # the schema: tbexp.sources.params.SimulatedParams
  - _self_
