"""A study's recordings on disk: folder layout, sidecar calibration, loading.

Layout::

    ROOT/
      tbexp.yaml                 # optional: study-wide calibration (and per-case sections)
      case2/
        tbexp.yaml               # optional: this case's calibration (overrides ROOT's)
        0.7deg/
          rep01.mp4
          rep02.mp4
          ...
        11.2deg/
          rep01.mp4 ... rep08.mp4
      case3/
        2.5deg/
          rep01.csv              # csv time series exported by another tracker also work

- a case folder is named as the case (``case1``, ``case2``, ``case3`` or any name);
- an angle folder is ``<θ0>deg`` with θ0 in degrees (``11.2deg``; ``11p2deg`` is also read);
  other folders are ignored;
- a repeat is any video (``.mp4 .mov .avi .mkv .m4v .mpg .mpeg .wmv``) or ``.csv`` file; its
  name without the extension is the repeat's name; other files (notes, thumbnails) are
  ignored. Repeats are sorted naturally (``rep2`` before ``rep10``).

Sidecar ``tbexp.yaml`` (YAML)::

    calibration:            # applies to every case
      fps: 240              # capture rate; a different rate in a file raises unless confirm_fps
      scale_px_per_m: 3900  # or leave it out to measure it from the ball (ball_diameter: 0.0508)
      length: 1.168
    cases:
      case2:
        calibration:
          rest_px: [812.4, 640.2]

``ROOT/<case>/tbexp.yaml`` may hold a ``calibration:`` mapping too; the later, more specific
one wins: ROOT ``calibration`` < ROOT ``cases.<case>.calibration`` < ``<case>/tbexp.yaml``.
The keys are the keyword arguments of :func:`~tbexp.sources.video.track_video` (videos) and
:func:`~tbexp.sources.csvfile.read_csv_record` (csv); ``length`` and ``cutoff`` serve both.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..record import Record
from .errors import DatasetError

__all__ = [
    "DatasetEntry",
    "discover",
    "load_entry",
    "load_calibration",
    "parse_angle_folder",
    "scan",
    "format_skipped",
    "VIDEO_EXTENSIONS",
    "CSV_EXTENSIONS",
    "SIDECAR_NAME",
]

VIDEO_EXTENSIONS = (".mp4", ".mov", ".avi", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv")
CSV_EXTENSIONS = (".csv",)
SIDECAR_NAME = "tbexp.yaml"

VIDEO_KEYS = frozenset({
    "length", "scale_px_per_m", "rest_px", "pivot_px", "rest", "fps", "confirm_fps", "window", "sigma",
    "start_px", "ball_diameter", "cutoff", "method", "settle_seconds", "settle_px", "min_sagitta_px",
    "mirror", "frame_count_tolerance", "min_contrast",
})
CSV_KEYS = frozenset({
    "time_column", "angle_column", "x_column", "scale", "length", "angle_unit", "cutoff", "time_scale",
    "jitter", "sep",
})

_ANGLE_RE = re.compile(r"^(-?\d+(?:[.p]\d+)?)\s*deg$", re.IGNORECASE)


@dataclass(frozen=True)
class DatasetEntry:
    """One repeat of one test on disk.

    Attributes
    ----------
    case:
        The case folder's name.
    theta0_deg:
        Release angle (deg) from the angle folder's name.
    repeat:
        The file name without its extension; ``None`` for an empty angle folder (kept as
        an entry so that the study records the failure: :func:`load_entry` raises).
    path:
        The file (or the empty folder).
    calibration:
        The merged sidecar calibration for this case.
    """

    case: str
    theta0_deg: float
    repeat: str | None
    path: str
    calibration: Mapping[str, Any] = field(default_factory=dict)

    @property
    def is_empty_folder(self) -> bool:
        """The angle folder holds no recording."""
        return self.repeat is None

    @property
    def kind(self) -> str:
        """``"video"``, ``"csv"`` or ``"empty"``."""
        if self.repeat is None:
            return "empty"
        return "csv" if os.path.splitext(self.path)[1].lower() in CSV_EXTENSIONS else "video"


def parse_angle_folder(name: str) -> float | None:
    """θ0 (deg) from an angle folder name (``"11.2deg"``, ``"11p2deg"``), else ``None``."""
    m = _ANGLE_RE.match(name.strip())
    if not m:
        return None
    return float(m.group(1).replace("p", "."))


def _natural_key(text: str):
    return [int(s) if s.isdigit() else s.lower() for s in re.split(r"(\d+)", text)]


def _read_sidecar(path: str) -> dict:
    import yaml

    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as exc:
        raise DatasetError(f"cannot read the sidecar: {exc}", path=path) from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise DatasetError("the sidecar must be a mapping (calibration:, cases:)", path=path)
    unknown = set(data) - {"calibration", "cases", "study", "notes"}
    if unknown:
        raise DatasetError(f"unknown sidecar sections {sorted(unknown)} (expected calibration, cases)", path=path)
    return data


def _check_calibration(cal: Any, path: str, where: str) -> dict:
    if cal is None:
        return {}
    if not isinstance(cal, dict):
        raise DatasetError(f"{where} must be a mapping of calibration keys", path=path)
    unknown = set(cal) - VIDEO_KEYS - CSV_KEYS
    if unknown:
        raise DatasetError(
            f"unknown calibration keys {sorted(unknown)} in {where} (allowed: {sorted(VIDEO_KEYS | CSV_KEYS)})",
            path=path,
        )
    out = dict(cal)
    for key in ("rest_px", "pivot_px", "start_px"):
        if key in out and out[key] is not None:
            value = out[key]
            if not (isinstance(value, (list, tuple)) and len(value) == 2):
                raise DatasetError(f"{where}.{key} must be [x, y] in px, got {value!r}", path=path)
            out[key] = (float(value[0]), float(value[1]))
    return out


def load_calibration(root: str | os.PathLike, case: str) -> dict:
    """The merged sidecar calibration of ``case`` under ``root`` (empty without sidecars).

    Raises
    ------
    DatasetError
        A sidecar that is not YAML, not a mapping, or has unknown keys (names the file).
    """
    root = os.fspath(root)
    cal: dict = {}
    top = os.path.join(root, SIDECAR_NAME)
    if os.path.isfile(top):
        data = _read_sidecar(top)
        cal.update(_check_calibration(data.get("calibration"), top, "calibration"))
        cases = data.get("cases") or {}
        if not isinstance(cases, dict):
            raise DatasetError("cases must be a mapping case -> {calibration: ...}", path=top)
        section = cases.get(case) or {}
        if not isinstance(section, dict):
            raise DatasetError(f"cases.{case} must be a mapping", path=top)
        cal.update(_check_calibration(section.get("calibration"), top, f"cases.{case}.calibration"))
    per_case = os.path.join(root, case, SIDECAR_NAME)
    if os.path.isfile(per_case):
        data = _read_sidecar(per_case)
        cal.update(_check_calibration(data.get("calibration"), per_case, "calibration"))
    return cal


def _angle_hint(name: str) -> str:
    """A "did you mean" for folder names that look like an angle (``3.3_degrees`` → ``3.3deg``)."""
    m = re.match(r"^\s*(-?\d+(?:[.p,]\d+)?)\s*[_ -]?\s*(?:°|d|deg|degs|degree|degrees)?\s*$", name, re.IGNORECASE)
    return f"; did you mean {m.group(1).replace(',', '.')}deg/?" if m else ""


def scan(root: str | os.PathLike, case: str) -> tuple[list[DatasetEntry], list[tuple[str, str]]]:  # noqa: C901
    """The recordings of ``case`` under ``root``, and what was skipped there, with the reason.

    Returns
    -------
    (entries, skipped)
        ``entries`` as :func:`discover` (unsorted); ``skipped``: ``(path, reason)`` for every
        folder and file under ``root/case`` that is not part of the layout.
    """
    root = os.fspath(root)
    if not os.path.isdir(root):
        raise DatasetError("dataset folder does not exist", path=root)
    case_dir = os.path.join(root, case)
    if not os.path.isdir(case_dir):
        present = sorted(d for d in os.listdir(root) if os.path.isdir(os.path.join(root, d)))
        raise DatasetError(f"no folder for case {case!r} (folders present: {present})", path=case_dir)
    calibration = load_calibration(root, case)
    entries: list[DatasetEntry] = []
    skipped: list[tuple[str, str]] = []
    media = VIDEO_EXTENSIONS + CSV_EXTENSIONS
    for name in sorted(os.listdir(case_dir)):
        folder = os.path.join(case_dir, name)
        if not os.path.isdir(folder):
            if name == SIDECAR_NAME or name.startswith("."):
                continue
            if os.path.splitext(name)[1].lower() in media:
                skipped.append((folder, "a recording outside an angle folder: move it into <angle>deg/"))
            continue
        theta0 = parse_angle_folder(name)
        if theta0 is None:
            inner = [d for d in os.listdir(folder) if os.path.isdir(os.path.join(folder, d))
                     and parse_angle_folder(d) is not None]
            if inner:
                skipped.append((folder, f"not an angle folder, but it holds angle folders ({', '.join(sorted(inner)[:3])}"
                                        "...): one level too deep, move them up into the case folder"))
            else:
                skipped.append((folder, f"not an angle folder (expected <angle>deg, e.g. 3.3deg){_angle_hint(name)}"))
            continue
        files = []
        for f in sorted(os.listdir(folder)):
            fp = os.path.join(folder, f)
            if os.path.isdir(fp):
                deep = [g for g in os.listdir(fp) if os.path.splitext(g)[1].lower() in media]
                if deep:
                    skipped.append((fp, f"a folder inside an angle folder with {len(deep)} recording(s): one level "
                                        "too deep, the recordings go directly into the angle folder"))
                continue
            if f.startswith("."):
                continue
            if os.path.splitext(f)[1].lower() in media:
                files.append(f)
            elif f != SIDECAR_NAME:
                skipped.append((fp, f"not a recording (extension {os.path.splitext(f)[1] or 'none'!s}; "
                                    f"expected {', '.join(media)})"))
        if not files:
            entries.append(DatasetEntry(case, theta0, None, folder, calibration))
            continue
        for f in sorted(files, key=_natural_key):
            entries.append(DatasetEntry(case, theta0, os.path.splitext(f)[0], os.path.join(folder, f), calibration))
    return entries, skipped


def format_skipped(skipped: list[tuple[str, str]], root: str, limit: int = 12) -> str:
    """The skipped items, one per line, relative to ``root``."""
    lines = [f"  {os.path.relpath(p, root)}{'/' if os.path.isdir(p) else ''}: {why}" for p, why in skipped[:limit]]
    if len(skipped) > limit:
        lines.append(f"  ... and {len(skipped) - limit} more")
    return "\n".join(lines)


def discover(root: str | os.PathLike, case: str) -> list[DatasetEntry]:
    """All recordings of ``case`` under ``root``, sorted by angle then repeat.

    Parameters
    ----------
    root:
        The study folder.
    case:
        The case folder's name.

    Returns
    -------
    list of DatasetEntry
        One per recording; an empty angle folder gives one entry with ``repeat=None``
        (loading it raises, so the study records that failure and goes on). Folders and
        files that are not part of the layout are skipped with a warning that lists them
        and says why (:func:`scan`).

    Raises
    ------
    DatasetError
        ``root`` or ``root/case`` missing, or no angle folder with a recording (names the
        folder and lists what was skipped, and why); an invalid sidecar.
    """
    import warnings

    root = os.fspath(root)
    entries, skipped = scan(root, case)
    case_dir = os.path.join(root, case)
    if not any(e.repeat is not None for e in entries):
        detail = f"; skipped:\n{format_skipped(skipped, root)}" if skipped else " (the folder holds none)"
        raise DatasetError(
            f"no recordings for case {case!r}: expected <angle>deg/<repeat>.<mp4|avi|mov|csv> folders inside{detail}",
            path=case_dir,
        )
    if skipped:
        warnings.warn(f"{case_dir}: skipped {len(skipped)} item(s) that are not part of the dataset layout:\n"
                      f"{format_skipped(skipped, root)}", stacklevel=2)
    entries.sort(key=lambda e: (e.theta0_deg, _natural_key(e.repeat or "")))
    return entries


def load_entry(entry: DatasetEntry, **overrides: Any) -> Record:
    """Load one recording: :func:`track_video` for a video, :func:`read_csv_record` for csv.

    Parameters
    ----------
    entry:
        From :func:`discover`.
    **overrides:
        Calibration keys overriding the sidecar's.

    Returns
    -------
    Record
        With ``meta`` case, theta0_deg, theta0 (rad), repeat added.

    Raises
    ------
    DatasetError
        An empty angle folder; SourceError subclasses from the readers.
    """
    import math

    if entry.repeat is None:
        raise DatasetError(f"empty folder: no recording for {entry.case} at {entry.theta0_deg:g} deg", path=entry.path)
    cal = {**entry.calibration, **overrides}
    if entry.kind == "csv":
        from .csvfile import read_csv_record

        record = read_csv_record(entry.path, **{k: v for k, v in cal.items() if k in CSV_KEYS})
    else:
        from .video import track_video

        record = track_video(entry.path, **{k: v for k, v in cal.items() if k in VIDEO_KEYS})
    return record.replace(meta={
        "case": entry.case,
        "theta0_deg": entry.theta0_deg,
        "theta0": math.radians(entry.theta0_deg),
        "repeat": entry.repeat,
    })
