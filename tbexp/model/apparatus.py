"""The apparatus of the paper's experiment: the constants every layer shares, stated once.

The model (:func:`model_defaults`, :class:`tbexp.model.pendulum.Barrier`,
:func:`~tbexp.model.pendulum.barrier_defaults`) takes its ω0, λ, μ, length, clearance, restitution
and side from here, and the structured schema and the case configs read them there
(``conf/case/_base.yaml`` does not repeat them). The paper's normalisation of
the product, 1.75, is an analysis constant: :data:`tbexp.signal.PAPER_NORMALIZATION`.

References
----------
docs/physics.md, sections "The model" and "Measurement chain".
"""

from __future__ import annotations

__all__ = ["OMEGA0", "VISCOUS", "FRICTION", "LENGTH", "BALL_DIAMETER", "MAGNET_ARM", "CLEARANCE", "RESTITUTION", "BARRIER_SIDE", "FRAME_RATE", "model_defaults"]

#: The identified model (paper eq. 5, appendix A4), normalised by the moment of inertia:
#: the linear natural frequency ω0 (rad/s),
OMEGA0 = 2.8247
#: the viscous damping λ (1/s)
VISCOUS = 0.0056
#: and the Coulomb friction μ (rad/s²).
FRICTION = 0.0056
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


def model_defaults() -> dict[str, object]:
    """The identified model of a case config where it says nothing: the paper's apparatus (appendix A4).

    The one statement of these defaults, with :func:`tbexp.model.pendulum.barrier_defaults` (``conf/case/_base.yaml``
    states none of them; the structured schema, :class:`tbexp.experiment.config.schema.CaseConfig`,
    reads them here).

    Examples
    --------
    >>> from tbexp.model.apparatus import model_defaults
    >>> model_defaults()["omega0"], model_defaults()["stiffness"]
    (2.8247, 'linear')
    """
    return {"stiffness": "linear", "omega0": OMEGA0, "viscous": VISCOUS, "friction": FRICTION, "length": LENGTH}
