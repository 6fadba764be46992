# Case 1: no impacts (the barrier is out of reach), friction and viscous damping only.
# Identified parameters of the paper (appendix A4), normalised by the moment of inertia.
name: case1
description: "Case 1: no impacts"
stiffness: linear        # 'linear' (paper eq. 5) or 'sin' (full pendulum)
omega0: 2.8247           # rad/s, linear natural frequency
viscous: 0.0056          # lambda, 1/s
friction: 0.0056         # mu, rad/s^2 (Coulomb)
length: 1.168            # m, pivot to ball centre
barrier:
  enabled: false
  clearance: 0.03        # m, delta
  restitution: 0.6       # r, eq. (6)
  side: -1               # the block is on the negative side; release on the positive side
  chatter_velocity: 1.0e-6   # rad/s, rebound speed below which the ball stays on the block
magnets:
  model: none
# initial angles (degrees): the Case 2 grid plus the identification (6) and validation (15) tests
angles_deg: [0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.0, 6.9, 8.6, 9.6, 11.2, 15.0]
