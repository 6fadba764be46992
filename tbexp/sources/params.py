"""The parameters of the built-in sources: one dataclass per source, the one place of their defaults.

Each source class names its parameter dataclass in its ``params`` attribute, as an analyzer
does. The structured-config node ``schema/source/<name>`` is generated from it
(:func:`tbexp.sources.registry.config_node`), ``conf/source/<name>.yaml`` extends that node,
and :func:`tbexp.sources.registry.build_params` turns a config mapping into an instance, so a
misspelt key or a wrong type is an error naming ``source.<key>`` before any test runs.

Validation that needs more than a type (a choice, a range, a key of a function) lives in
``__post_init__``; each message starts with the field's name, so the error names the key.

Examples
--------
>>> SimulatedParams().duration
300.0
>>> SimulatedParams(solver="rk4")
Traceback (most recent call last):
...
ValueError: solver must be one of auto | exact | fast | dop853 | general, got 'rk4'
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from ..model.apparatus import FRAME_RATE
from ..model.simulate import SOLVERS

__all__ = ["NoiseParams", "VirtualExperimentOptions", "SimulatedParams", "MeasuredParams", "VideoParams",
           "CsvParams", "check_choice", "check_keys_of"]

DIFFERENTIATE = ("auto", "always", "never")
UNSETTLED = ("warn", "fail", "ignore")


def check_choice(name: str, value: Any, options: Iterable[Any]) -> None:
    """Raise ``ValueError("<name> must be one of …")`` unless ``value`` is one of ``options``."""
    import difflib

    opts = tuple(options)
    if value not in opts:
        close = difflib.get_close_matches(str(value), list(map(str, opts)), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{name} must be one of {' | '.join(map(str, opts))}, got {value!r}{hint}")


def check_keys_of(name: str, mapping: dict[str, Any], allowed: Iterable[str]) -> None:
    """Raise ``ValueError("<name>.<key>: unknown key …")`` for a key of ``mapping`` not in ``allowed``."""
    import difflib

    known = sorted(set(allowed))
    for key in mapping:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; known: {', '.join(known)}"
            raise ValueError(f"{name}.{key}: unknown key{hint}")


@dataclass(frozen=True)
class NoiseParams:
    """Repeat-to-repeat variation of simulated tests (all rms)."""

    enabled: bool = True
    release_angle_deg: float = 0.05  # scatter of the release angle
    restitution: float = 0.02  # scatter of r between repeats
    angle_deg: float = 0.005  # measurement noise on theta, as camera tracking

    def __post_init__(self):
        for key in ("release_angle_deg", "restitution", "angle_deg"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{key} must be a non-negative rms, got {v!r}")


@dataclass(frozen=True)
class VirtualExperimentOptions:
    """With ``render: true``: the knobs of :func:`~tbexp.sources.render_video` (:class:`~tbexp.sources.render.RenderSettings`) and of
    :func:`~tbexp.sources.track_video` (``+source.options.render.resolution=[1280,320]``)."""

    render: dict[str, Any] = field(default_factory=dict)
    track: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.render:  # the renderer's knobs (the record and the path are the source's)
            from .render import RenderSettings

            check_keys_of("render", self.render, {f.name for f in dataclasses.fields(RenderSettings)})
        if self.track:
            from .dataset import VIDEO_KEYS

            check_keys_of("track", self.track, VIDEO_KEYS | {"min_score", "decoder_threads"})


@dataclass(frozen=True)
class SimulatedParams:
    """The simulated source: :func:`tbexp.simulate` with realistic scatter and camera noise."""

    duration: float = 300.0  # s; with settle set, the longest record
    settle: float | None = 5.0  # s after the pendulum comes to rest (null: the fixed duration)
    rate: float = FRAME_RATE  # Hz, the camera's frame rate
    solver: str = "auto"  # auto | exact | fast | dop853 (general = dop853)
    noise: NoiseParams = field(default_factory=NoiseParams)
    differentiate: str = "auto"  # auto (when angle noise > 0) | always | never
    render: bool = False  # route each repeat through render -> track (a virtual experiment)
    cutoff: float = 10.0  # Hz, the paper's Butterworth low-pass (appendix A3)
    order: int = 3
    options: VirtualExperimentOptions = field(default_factory=VirtualExperimentOptions)

    def __post_init__(self):
        check_choice("solver", self.solver, SOLVERS)
        check_choice("differentiate", self.differentiate, DIFFERENTIATE)


@dataclass(frozen=True)
class MeasuredParams:
    """Recordings on disk in the dataset layout ``ROOT/<case>/<angle>deg/<repeat>.<ext>``."""

    root: str  # the dataset folder (required)
    sanity: bool = True  # check the swing frequency against the case model, and settling
    frequency_tolerance: float = 0.25  # relative; a larger mismatch fails the test ("frame rate wrong?")
    unsettled: str = "warn"  # warn | fail | ignore: a record that ends before the motion settled
    cutoff: float = 10.0  # Hz, the paper's Butterworth low-pass (appendix A3)
    order: int = 3
    # keys of the dataset's sidecar ROOT/tbexp.yaml that override it (+source.calibration.<key>=…)
    calibration: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        check_choice("unsettled", self.unsettled, UNSETTLED)
        check_keys_of("calibration", self.calibration, self._calibration_keys())

    @staticmethod
    def _calibration_keys() -> frozenset:
        from .dataset import CSV_KEYS, VIDEO_KEYS

        return VIDEO_KEYS | CSV_KEYS


@dataclass(frozen=True)
class VideoParams(MeasuredParams):
    """Videos (and csv files) under ``root``, tracked with :func:`~tbexp.sources.track_video`."""

    fps: float | None = None  # override of the file's frame rate (phones store playback rates)
    confirm_fps: bool = False  # accept an fps that disagrees with the file's


@dataclass(frozen=True)
class CsvParams(MeasuredParams):
    """Csv time series under ``root``, read with :func:`~tbexp.sources.read_csv_record`."""

    @staticmethod
    def _calibration_keys() -> frozenset:
        from .dataset import CSV_KEYS

        return CSV_KEYS
