"""Records from csv time series exported by other trackers (and back).

A csv file has a header row and one row per sample: a time column and either an angle
column (rad or deg) or a horizontal-position column with a scale (metres per unit), from
which θ = asin(x·scale / L) (exact geometry of the ball on its arc). θ' and θ'' are always
recomputed with the paper's chain (gradient, 10 Hz zero-phase Butterworth, gradient), so a
record read from csv is analysed exactly like a tracked or simulated one.

Time must be uniform: slightly jittery stamps (every step within ``jitter`` of the median
step; typical of exported frame times) are resampled onto a uniform grid by linear
interpolation (``meta["resampled"] = True``); a missing stretch (a step longer than
``1 + jitter`` median steps) or non-increasing time is an error naming the file and row.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model.apparatus import LENGTH
from ..record import Record
from ..signal.differentiate import velocity_acceleration
from .errors import CsvError

__all__ = ["read_csv_record", "write_csv_record", "ANGLE_COLUMN_NAMES", "POSITION_COLUMN_NAMES"]

#: Column names tried, in order, when ``angle_column`` is not given.
ANGLE_COLUMN_NAMES = ("theta", "angle", "theta_rad", "theta_deg", "angle_deg", "angle_rad")
#: Column names tried when neither an angle column nor ``x_column`` is found.
POSITION_COLUMN_NAMES = ("x", "x_m", "position", "x_px")


def _pick(columns: Sequence[str], candidates: Sequence[str]) -> str | None:
    lower = {c.strip().lower(): c for c in columns}
    for name in candidates:
        if name in lower:
            return lower[name]
    return None


def _numeric(df, column: str, path: str) -> np.ndarray:
    import pandas as pd

    values = pd.to_numeric(df[column], errors="coerce").to_numpy(float)
    bad = np.nonzero(~np.isfinite(values))[0]
    if bad.size:
        row = int(bad[0]) + 2  # 1-based, after the header line
        raise CsvError(
            f"column {column!r} has a missing or non-numeric value at line {row} "
            f"({df[column].iloc[bad[0]]!r}; {bad.size} bad values)",
            path=path,
        )
    return values


def read_csv_record(  # noqa: C901
    path: str | os.PathLike,
    *,
    time_column: str = "t",
    angle_column: str | None = None,
    x_column: str | None = None,
    scale: float | None = None,
    length: float = LENGTH,
    angle_unit: str = "rad",
    cutoff: float = 10.0,
    time_scale: float = 1.0,
    jitter: float = 0.25,
    sep: str | None = None,
) -> Record:
    """Read a csv time series of the pendulum into a :class:`~tbexp.record.Record`.

    Parameters
    ----------
    path:
        The csv file (header row; ``,`` ``;`` or tab separated, detected).
    time_column:
        Time column (s, or seconds × ``time_scale``).
    angle_column:
        Angle column; default: the first of :data:`ANGLE_COLUMN_NAMES` present, else a
        position column is used.
    x_column:
        Horizontal position of the ball centre from the rest point (units × ``scale`` = m);
        used when given or when no angle column exists.
    scale:
        Metres per unit of the position column (e.g. ``1/3900`` for pixels at 3900 px/m);
        required with a position column.
    length:
        Pivot to ball centre L (m), for positions.
    angle_unit:
        ``"rad"`` or ``"deg"``; a column whose name ends in ``_deg`` is read in degrees.
    cutoff:
        Butterworth cut-off (Hz) for θ'.
    time_scale:
        Seconds per unit of the time column (``1e-3`` for ms).
    jitter:
        Allowed relative deviation of a time step from the median step.
    sep:
        Column separator; default detected.

    Returns
    -------
    Record
        ``meta``: source="csv", path, rate, columns used, resampled.

    Raises
    ------
    CsvError
        Unreadable file, missing column (names it and lists the columns), non-numeric
        values (names the line), time not increasing, time gaps, bad units.
    """
    import pandas as pd

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise CsvError("csv file does not exist", path=path)
    try:
        df = pd.read_csv(path, sep=sep, engine="python", comment="#", skipinitialspace=True)
    except Exception as exc:  # pandas raises a zoo of exceptions
        raise CsvError(f"cannot read as csv: {exc}", path=path) from exc
    df.columns = [str(c).strip() for c in df.columns]
    cols = list(df.columns)
    if len(df) < 32:
        raise CsvError(f"only {len(df)} rows: too short for the differentiation filter (32 or more)", path=path)
    if time_column not in df.columns:
        raise CsvError(f"no time column {time_column!r} (columns: {cols})", path=path)

    if angle_column is not None and x_column is not None:
        raise CsvError("give angle_column or x_column, not both", path=path)
    if angle_column is None and x_column is None:
        angle_column = _pick(cols, ANGLE_COLUMN_NAMES)
        if angle_column is None:
            x_column = _pick(cols, POSITION_COLUMN_NAMES)
        if angle_column is None and x_column is None:
            raise CsvError(
                f"no angle column ({', '.join(ANGLE_COLUMN_NAMES)}) or position column "
                f"({', '.join(POSITION_COLUMN_NAMES)}); columns: {cols}. Name it with angle_column= or x_column=",
                path=path,
            )
    t = _numeric(df, time_column, path) * float(time_scale)
    if angle_column is not None:
        if angle_column not in df.columns:
            raise CsvError(f"no angle column {angle_column!r} (columns: {cols})", path=path)
        unit = "deg" if angle_column.lower().endswith("_deg") else ("rad" if angle_column.lower().endswith("_rad") else angle_unit)
        if unit not in ("rad", "deg"):
            raise CsvError(f"angle_unit must be 'rad' or 'deg', got {angle_unit!r}", path=path)
        theta = _numeric(df, angle_column, path)
        if unit == "deg":
            theta = np.radians(theta)
        used: dict[str, Any] = {"time_column": time_column, "angle_column": angle_column, "angle_unit": unit}
    else:
        assert x_column is not None  # neither given: refused above
        if x_column not in df.columns:
            raise CsvError(f"no position column {x_column!r} (columns: {cols})", path=path)
        if scale is None:
            raise CsvError(
                f"position column {x_column!r} needs scale= (metres per unit of the column)", path=path
            )
        x = _numeric(df, x_column, path) * float(scale)
        ratio = x / float(length)
        if np.any(np.abs(ratio) > 1.0):
            i = int(np.argmax(np.abs(ratio) > 1.0))
            raise CsvError(
                f"position {x[i]:.4g} m at line {i + 2} is farther from the rest point than the pendulum "
                f"length {length} m: wrong scale?",
                path=path,
            )
        theta = np.arcsin(ratio)
        used = {"time_column": time_column, "x_column": x_column, "scale": float(scale)}

    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise CsvError(f"time is not increasing at line {i + 3} (t = {t[i + 1]!r} after {t[i]!r})", path=path)
    step = float(np.median(dt))
    dev = np.abs(dt - step) / step
    resampled = False
    if np.any(dt > (1.0 + jitter) * step):
        i = int(np.argmax(dt > (1.0 + jitter) * step))
        raise CsvError(
            f"gap in time before line {i + 3}: step {dt[i]:.6g} s after t = {t[i]:.6g} s, median step {step:.6g} s",
            path=path,
        )
    if np.any(dev > jitter):
        i = int(np.argmax(dev > jitter))
        raise CsvError(f"irregular time step at line {i + 3}: {dt[i]:.6g} s vs median {step:.6g} s", path=path)
    if np.max(dev) > 1e-6:
        step = float((t[-1] - t[0]) / (t.size - 1))  # the mean step: jitter averages out
        n = t.size
        t_uniform = t[0] + step * np.arange(n)
        t_uniform = t_uniform[t_uniform <= t[-1] + 1e-9 * step]
        theta = np.interp(t_uniform, t, theta)
        t = t_uniform
        resampled = True
    t = t - t[0]
    rate = 1.0 / step
    omega, alpha = velocity_acceleration(t, theta, cutoff=cutoff, order=3)
    meta = {"source": "csv", "path": path, "rate": rate, "resampled": resampled, "cutoff": float(cutoff),
            "length": float(length), **used}
    if not math.isfinite(rate):
        raise CsvError("cannot infer a sampling rate", path=path)
    return Record(t=t, theta=theta, omega=np.asarray(omega), alpha=np.asarray(alpha), meta=meta)


def write_csv_record(record: Record, path: str | os.PathLike, *, float_format: str = "%.10g") -> str:
    """Write ``t, theta, omega, alpha`` (s, rad, rad/s, rad/s²) with a header row.

    Returns
    -------
    The path written.
    """
    path = os.fspath(path)
    data = np.column_stack([record.t, record.theta, record.omega, record.alpha])
    np.savetxt(path, data, delimiter=",", header="t,theta,omega,alpha", comments="", fmt=float_format)
    return path
