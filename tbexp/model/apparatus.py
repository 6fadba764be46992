"""The apparatus of the paper's experiment: the constants every layer shares, stated once.

The case configs (``conf/case/_base.yaml``) carry the same values as data; a test
(``tests/test_config_defaults.py``) asserts that the two agree.

References
----------
docs/physics.md, sections "The model" and "Measurement chain".
"""

from __future__ import annotations

__all__ = ["LENGTH", "CLEARANCE", "RESTITUTION", "BARRIER_SIDE", "FRAME_RATE"]

#: Pivot to ball centre (m).
LENGTH = 1.168
#: Ball-to-block clearance δ of Case 2 and 3 (m); the barrier angle is −asin(δ/L).
CLEARANCE = 0.03
#: Coefficient of restitution r of the steel block (eq. 6).
RESTITUTION = 0.6
#: The block stands on the negative side; the pendulum is released on the positive side.
BARRIER_SIDE = -1
#: The camera's frame rate (Hz), 240 fps.
FRAME_RATE = 240.0
