"""tbexp: time-bandwidth experiments on nonlinear time-invariant oscillators.

Public face (see README.md and docs/):

- :func:`simulate` — one simulated free response (:class:`Record`);
- :func:`analyze` — the T-B metrics of a record;
- :func:`track_video` — a record from a 240 fps video;
- :func:`identify` — model parameters from a measured record;
- the subpackages ``tbexp.signal`` (the science as pure functions on arrays) and
  ``tbexp.model``, reachable as attributes after ``import tbexp``.
"""

from __future__ import annotations

__all__ = ["Energies", "Event", "Record", "simulate", "analyze", "track_video", "identify", "signal", "model",
           "__version__"]
_SUBPACKAGES = ("signal", "model")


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
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'tbexp' has no attribute {name!r}")
