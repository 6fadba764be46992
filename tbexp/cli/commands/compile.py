"""``tbexp compile``: compile the numba kernels once, into numba's cache, before they are needed.

numba compiles a kernel the first time it is called and caches the machine code next to
the source (:mod:`tbexp.signal._jit`). Without this step the first Case 3 sweep pays about
15 s, the first ``tbexp track`` about 30 s, and every process that starts before the
cache is written (a parallel sweep's workers, the test suite's workers) pays them again.
``make setup`` runs it after the install.

The kernels are compiled by running small pieces of the real work, so that every kernel
is compiled for the argument types the real work gives it: the three cases simulated
with the fast solver and their T-B metrics (the model's kernels), and a short rendered clip
tracked automatically and by the paper's method (the video kernels). The two parts run in
two processes at once when the machine has two cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

__all__ = ["main", "compile_part", "PARTS"]

#: the parts, in the order they are listed
PARTS = ("model", "video")


def _model() -> None:
    import tbexp
    from tbexp.signal import time_bandwidth

    for case, theta0 in (("case1", 6.0), ("case2", 11.2), ("case3", 6.9)):
        rec = tbexp.simulate(case, theta0, duration=6.0, rate=240.0)
        time_bandwidth(rec.t, rec.omega)


def _video() -> None:
    import tbexp
    from tbexp.sources import render_video, track_video

    rec = tbexp.simulate("case2", 11.2, duration=4.0, rate=60.0)
    with tempfile.TemporaryDirectory(prefix="tbexp-compile-") as tmp:
        path = os.path.join(tmp, "warm.mp4")
        # the renderer's default pixel scale (full HD at 14 in), cropped to the band the swing spans
        render_video(rec, path, resolution=(1280, 320), noise=2.0, seed=1)
        track_video(path)
        track_video(path, method="paper")


def compile_part(part: str) -> float:
    """Run part ``part`` (one of :data:`PARTS`) and return its wall time in s."""
    t0 = time.perf_counter()
    {"model": _model, "video": _video}[part]()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    """``tbexp compile [--jobs N]``."""
    p = argparse.ArgumentParser(prog="tbexp compile", description=__doc__.split("\n\n")[0])
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes (default: 2, or 1 on one core)")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs must be at least 1, got {args.jobs}")
    try:
        import numba  # noqa: F401
    except ImportError:
        print("tbexp compile: numba is not installed; the plain kernels need no compiling")
        return 0
    t0 = time.perf_counter()
    if args.jobs == 1:
        times = [compile_part(part) for part in PARTS]
    else:
        with ProcessPoolExecutor(min(args.jobs, len(PARTS)), mp_context=get_context("spawn")) as pool:
            times = list(pool.map(compile_part, PARTS))
    parts = ", ".join(f"{part} {t:.0f} s" for part, t in zip(PARTS, times, strict=True))
    print(f"tbexp compile: the numba kernels are compiled and cached ({parts}; {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
