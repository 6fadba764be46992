# The apparatus and the identified model shared by every case (paper appendix A4): each case
# file names this base first in its defaults list and states only what differs.
# Parameters are normalised by the moment of inertia. tbexp.model.cases.load_case composes
# the same way as Hydra (base, then the case file), so `tbexp.simulate("case2", ...)` and
# `tbexp case=case2` read the same values.
name: ???
description: ""
stiffness: linear        # 'linear' (paper eq. 5) or 'sin' (full pendulum)
omega0: 2.8247           # rad/s, linear natural frequency
viscous: 0.0056          # lambda, 1/s
friction: 0.0056         # mu, rad/s^2 (Coulomb)
length: 1.168            # m, pivot to ball centre (tbexp.model.apparatus.LENGTH)
barrier:
  enabled: false
  clearance: 0.03        # m, delta
  restitution: 0.6       # r, eq. (6)
  side: -1               # the block is on the negative side; release on the positive side
  chatter_velocity: 1.0e-6   # rad/s, rebound speed below which the ball stays on the block
magnets:
  model: none
angles_deg: ???
