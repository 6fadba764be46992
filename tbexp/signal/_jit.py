"""numba's ``njit(cache=True)`` that still works where the cache cannot be written.

numba caches compiled code next to the source (``__pycache__``), else in the user's cache
directory, else in ``NUMBA_CACHE_DIR``. When none of them is writable (a read-only install,
a locked-down home), numba refuses to decorate; then the cache goes to a per-user directory
under the system's temporary directory, and if even that fails the function is compiled
without a cache (every process pays the compile once).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any

__all__ = ["jit", "fallback_cache_dir"]


def fallback_cache_dir() -> str:
    """The cache directory used when numba finds no writable one of its own."""
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return os.path.join(tempfile.gettempdir(), f"tbexp-numba-cache-{uid}")


def jit(fn: Callable[..., Any], **options: Any) -> Any:
    """``numba.njit(cache=True, **options)(fn)``, falling back to a temporary cache dir, then to no cache."""
    import numba
    from numba.core import config

    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:  # "cannot cache function …: no locator available"
        pass
    previous = getattr(config, "CACHE_DIR")  # noqa: B009 - numba.config is dynamic (mypy)
    try:
        path = fallback_cache_dir()
        os.makedirs(path, exist_ok=True)
        setattr(config, "CACHE_DIR", path)  # noqa: B010
        return numba.njit(cache=True, **options)(fn)
    except (RuntimeError, OSError):
        setattr(config, "CACHE_DIR", previous)  # noqa: B010
        return numba.njit(cache=False, **options)(fn)
