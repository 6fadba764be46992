# The apparatus and the identified model shared by every case (paper appendix A4): each case
# file names this base first in its defaults list and states only what differs.
# Parameters are normalised by the moment of inertia. tbexp.model.cases.load_case composes
# the same way as Hydra (base, then the case file), so `tbexp.simulate("case2", ...)` and
# `tbexp case=case2` read the same values.
name: ???
description: ""
# The identified model: stiffness ('linear', paper eq. 5, or 'sin', the full pendulum), omega0
# (rad/s, linear natural frequency), viscous (lambda, 1/s), friction (mu, rad/s^2, Coulomb) and
# length (m, pivot to ball centre) default to the apparatus's (tbexp.model.apparatus.model_defaults);
# a case states them only where it differs.
# barrier: off by default; its clearance delta, restitution r (eq. 6), side and chatter velocity
# default to the model's (tbexp.model.pendulum.barrier_defaults, from tbexp.model.apparatus)
magnets:
  model: none
angles_deg: ???
