"""The one switch between the compiled video kernels and their plain path: ``TBEXP_VIDEO_KERNELS``.

``compiled`` (the default): the kernels of ``_binary``, ``_silhouette``, ``_morphology``,
``_motion``, ``_texture`` and ``_match_kernels`` are numba-compiled (:func:`tbexp.signal._jit.jit`).
``plain``: no numba. :mod:`._kernels` hands out the NumPy/OpenCV references of
:mod:`._reference` instead, and :func:`jit` leaves the kernel modules' functions as Python
(what little of them still runs, e.g. the smear's shifts, runs under the interpreter). For
debugging and for platforms without numba: if numba cannot be imported, the plain path is
taken with one warning. Any other value is refused (:class:`~tbexp.sources.errors.VideoError`,
one line). The variable is read here, once, at the first import of
:mod:`tbexp.sources.video`; a change needs a new process.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import VideoError

#: The environment variable that selects the kernels.
ENV = "TBEXP_VIDEO_KERNELS"
#: Its settings.
SETTINGS = ("compiled", "plain")


def _numba_imports() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _read() -> str:
    """The setting of :data:`ENV` (``compiled`` when unset), ``plain`` with one warning when numba cannot be imported."""
    value = os.environ.get(ENV, "").strip().lower() or "compiled"
    if value not in SETTINGS:
        raise VideoError(f"{ENV}={os.environ[ENV]!r}: expected one of {', '.join(SETTINGS)}")
    if value == "compiled" and not _numba_imports():
        warnings.warn(f"numba cannot be imported: the video kernels take their plain path ({ENV}=plain)", RuntimeWarning,
                      stacklevel=2)
        value = "plain"
    return value


#: ``"compiled"`` or ``"plain"``: the kernels in use in this process.
KERNELS: str = _read()
COMPILED: bool = KERNELS == "compiled"

#: The kernels' unsigned index type: numba's on the compiled path, NumPy's on the plain one.
uintp: Any = np.uintp
if COMPILED:
    import numba

    uintp = numba.uintp


def jit(fn: Callable[..., Any], **options: Any) -> Any:
    """:func:`tbexp.signal._jit.jit` of ``fn`` (numba, cached) on the compiled path; ``fn`` itself on the plain one."""
    if not COMPILED:
        return fn
    from ...signal._jit import jit as compile_

    return compile_(fn, **options)
