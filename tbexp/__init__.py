"""tbexp: time-bandwidth experiments on nonlinear time-invariant oscillators.

Public face (see docs and ARCHITECTURE.md):

- :func:`simulate` — one simulated free response (:class:`Record`);
- :func:`analyze` — the T-B metrics of a record;
- :func:`track_video` — a record from a 240 fps video;
- :func:`identify` — model parameters from a measured record.
"""

from __future__ import annotations

__all__ = ["Energies", "Event", "Record", "simulate", "analyze", "track_video", "identify", "__version__"]


def __getattr__(name):  # lazy: `import tbexp` imports no numpy (the `tbexp` command's rerun memo runs first)
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("tbexp")
        except PackageNotFoundError:  # a source tree on sys.path, not installed
            return "0+unknown"
    if name in ("Energies", "Event", "Record"):
        from . import record

        return getattr(record, name)
    if name == "simulate":
        from .model.simulate import simulate

        return simulate
    if name == "analyze":
        from .analyzers.pipeline import analyze

        return analyze
    if name == "track_video":
        from .sources.video import track_video

        return track_video
    if name == "identify":
        from .identify import identify

        return identify
    raise AttributeError(f"module 'tbexp' has no attribute {name!r}")
