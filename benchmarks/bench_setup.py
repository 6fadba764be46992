"""Benchmark: a fresh machine's set-up, the installer (pip against uv) and the kernels' first use (cold against compiled).

    .venv/bin/python benchmarks/bench_setup.py [--skip-pip]

1. The lock (``requirements/lock.txt``, extras test,cluster,ui) installed into a new venv by
   pip, then by uv with ``--compile-bytecode`` (what ``tools/setup.sh`` runs), each with its
   own empty download cache: wall time of each, and uv's as a ratio of pip's.
2. The first use of the numba kernels in a new process, a Case 3 simulation (the fast solver)
   and a short rendered clip tracked (the video kernels), with an empty numba cache, and
   again after ``tbexp compile`` filled it: wall times and their ratio, and the time of
   ``tbexp compile`` itself.

Both baselines are measured in the same run of this script. The machine is shared: the load
average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"
EXTRAS = "test,cluster,ui"

FIRST_USE = """
import os, tempfile, tbexp
from tbexp.sources import render_video, track_video
tbexp.simulate("case3", 6.9, duration=20.0)
rec = tbexp.simulate("case2", 11.2, duration=3.0, rate=60.0)
with tempfile.TemporaryDirectory() as d:
    p = os.path.join(d, "c.mp4")
    render_video(rec, p, scale_px_per_m=3900.0, resolution=(1280, 320), noise=2.0, seed=2)
    track_video(p)
"""


def _timed(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"bench_setup: {' '.join(cmd[:4])}… failed:\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t0


def _new_venv(d: Path) -> Path:
    venv.EnvBuilder(with_pip=True).create(d)
    return d / "bin" / "python"


def bench_installers(tmp: Path, skip_pip: bool) -> None:
    py_uv = _new_venv(tmp / "uv")
    _timed([str(py_uv), "-m", "pip", "install", "--quiet", "-c", str(LOCK), "pip", "uv"])
    uv_env = {**os.environ, "UV_CACHE_DIR": str(tmp / "uv-cache")}
    t_uv = _timed([str(py_uv.parent / "uv"), "pip", "install", "--quiet", "--compile-bytecode", "--python", str(py_uv),
                   "-c", str(LOCK), "-e", f".[{EXTRAS}]"], uv_env)
    print(f"install (135 packages, empty download cache): uv {t_uv:.1f} s", end="")
    if skip_pip:
        print()
        return
    py_pip = _new_venv(tmp / "pip")
    pip_env = {**os.environ, "PIP_CACHE_DIR": str(tmp / "pip-cache")}
    t_pip = _timed([str(py_pip), "-m", "pip", "install", "--quiet", "-c", str(LOCK), "-e", f".[{EXTRAS}]"], pip_env)
    print(f", pip {t_pip:.1f} s: uv/pip = {t_uv / t_pip:.2f}")


def bench_first_use(tmp: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "numba-cold"), "MPLBACKEND": "Agg"}
    cold = _timed([sys.executable, "-c", FIRST_USE], env)
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba-warm")
    t_compile = _timed([sys.executable, "-m", "tbexp.cli", "compile"], env)
    warm = _timed([sys.executable, "-c", FIRST_USE], env)
    print(f"first use (Case 3 + a tracked clip, new process): cold cache {cold:.1f} s, after tbexp compile "
          f"{warm:.1f} s: compiled/cold = {warm / cold:.2f}; tbexp compile itself {t_compile:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip-pip", action="store_true", help="measure uv only (pip takes 1-3 min)")
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    tmp = Path(tempfile.mkdtemp(prefix="tbexp-bench-setup-"))
    try:
        bench_installers(tmp, args.skip_pip)
        bench_first_use(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
