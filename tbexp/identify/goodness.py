"""The goodness of fit of identified parameters on another record: R² of θ(t) (paper appendix A4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .response import _params_of, _response_of, _uniform, release_angle

__all__ = ["GoodnessOfFit", "goodness_of_fit"]


@dataclass(frozen=True, eq=False)
class GoodnessOfFit:
    """Identified parameters checked against another record (paper appendix A4).

    Attributes
    ----------
    r2 : float
        Coefficient of determination of θ(t) over the whole record, 1 − SS_res/SS_tot
        (the paper's figure of merit: 0.9967 on its 15° test).
    residual_rms : float
        rms of θ_measured − θ_model (rad).
    n : int
        Number of samples.
    theta0 : float
        Release angle used for the prediction (rad, about the offset).
    t, theta_measured, theta_model : numpy.ndarray
        The compared series (s, rad; the model includes the offset).
    """

    r2: float
    residual_rms: float
    n: int
    theta0: float
    t: np.ndarray
    theta_measured: np.ndarray
    theta_model: np.ndarray


def goodness_of_fit(params, record, *, theta0: float | None = None) -> GoodnessOfFit:
    """Predict a record with identified parameters and score it by R² (paper appendix A4).

    Parameters
    ----------
    params : Identification, PendulumModel or mapping
        An :class:`Identification`, a :class:`PendulumModel`, or a mapping with ``omega0``,
        ``viscous``, ``friction`` (and optionally ``offset``).
    record : Record
        The validation record (a different test: the paper uses 15° after identifying on 6°).
    theta0 : float or None
        Release angle (rad, about the offset). Default: from the first tenth of a period of
        the record (:func:`release_angle`); no other parameter is adjusted.

    Returns
    -------
    GoodnessOfFit
        R² = 1 − SS_res/SS_tot of θ(t) over the whole record, rms residual, the series.

    References
    ----------
    Paper appendix A4 and Extended Data Fig. 6 (R² = 0.9967 on the 15° test).

    Examples
    --------
    >>> import tbexp
    >>> from tbexp.model import case_model
    >>> v = goodness_of_fit(case_model("case1"), tbexp.simulate("case1", 6.0, duration=60.0))
    >>> bool(v.r2 > 0.999999)
    True
    """
    p = _params_of(params)
    t, y = _uniform(record)
    th0 = float(theta0) if theta0 is not None else release_angle(t, y, p["omega0"], p["offset"])
    th = _response_of(t, p, theta0=th0)
    res = y - th
    ss = float(res @ res)
    sstot = float(np.sum((y - y.mean()) ** 2))
    if sstot <= 0:
        raise ValueError("validation record is constant: R² undefined")
    return GoodnessOfFit(
        r2=1.0 - ss / sstot,
        residual_rms=math.sqrt(ss / len(y)),
        n=len(y),
        theta0=th0,
        t=np.asarray(record.t, float),
        theta_measured=y,
        theta_model=th,
    )
