"""The apparatus of the paper's experiment: the constants every layer shares, stated once.

The model's barrier (:class:`tbexp.model.pendulum.Barrier`, :func:`~tbexp.model.pendulum.barrier_defaults`)
takes its clearance, restitution and side from here, and the structured schema and the case
configs read them there (``conf/case/_base.yaml`` does not repeat them). The paper's normalisation of
the product, 1.75, is an analysis constant: :data:`tbexp.signal.PAPER_NORMALIZATION`.

References
----------
docs/physics.md, sections "The model" and "Measurement chain".
"""

from __future__ import annotations

__all__ = ["LENGTH", "BALL_DIAMETER", "MAGNET_ARM", "CLEARANCE", "RESTITUTION", "BARRIER_SIDE", "FRAME_RATE"]

#: Pivot to ball centre (m).
LENGTH = 1.168
#: Diameter of the steel ball (m), 2 in: the video's pixel scale can be measured from it.
BALL_DIAMETER = 0.0508
#: Pivot to the ball's magnet Lm (m), L + ball radius + half the disc (docs/physics.md §5).
MAGNET_ARM = 1.1986
#: Ball-to-block clearance δ of Case 2 and 3 (m); the barrier angle is −asin(δ/L).
CLEARANCE = 0.03
#: Coefficient of restitution r of the steel block (eq. 6).
RESTITUTION = 0.6
#: The block stands on the negative side; the pendulum is released on the positive side.
BARRIER_SIDE = -1
#: The camera's frame rate (Hz), 240 fps.
FRAME_RATE = 240.0
