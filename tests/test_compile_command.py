"""``tbexp compile``: the numba kernels compiled once into their cache, then loaded, not compiled again."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tbexp.cli.commands import compile as compile_command

BUDGET = 1800  # s: a cold compile on a loaded 2-core machine

_STATS = """
import json, sys
from tbexp.cli.commands.compile import compile_part
for part in ("model", "video"):
    compile_part(part)
from tbexp.model import _fast_kernel
from tbexp.signal import _spectral
from tbexp.sources.video import _match_kernels, _motion, _silhouette, _texture
out = {}
for name, d in (("solve", _fast_kernel.solve), ("spectral_forms", _spectral.spectral_forms),
                ("silhouette", _silhouette.silhouette), ("climb_peak", _match_kernels.climb_peak),
                ("opened_motion", _motion.opened_motion), ("lk_texture", _texture.lk_texture)):
    out[name] = {"hits": sum(d.stats.cache_hits.values()), "misses": sum(d.stats.cache_misses.values())}
json.dump(out, sys.stdout)
"""


@pytest.mark.slow  # a cold compile of every kernel: about a minute of CPU
def test_after_tbexp_compile_a_new_process_loads_every_kernel_from_the_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "TBEXP_VIDEO_KERNELS": "compiled",
           "MPLBACKEND": "Agg"}
    first = subprocess.run([sys.executable, "-m", "tbexp.cli", "compile"], capture_output=True, text=True,
                           env=env, timeout=BUDGET)
    assert first.returncode == 0, first.stderr[-2000:]
    assert "compiled and cached" in first.stdout
    cached = {p.name.split("-")[0] for p in (tmp_path / "cache").rglob("*.nbi")}
    assert {"_fast_kernel.solve", "_spectral.spectral_forms", "_silhouette._kernel.locals._silhouette",
            "_match_kernels._correlation_at", "_motion.opened_motion"} <= cached
    second = subprocess.run([sys.executable, "-c", _STATS], capture_output=True, text=True, env=env,
                            timeout=BUDGET, cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-2000:]
    stats = json.loads(second.stdout)
    for name, s in stats.items():
        assert s["misses"] == 0 and s["hits"] >= 1, (name, s)


def test_compile_refuses_fewer_than_one_job(capsys):
    with pytest.raises(SystemExit) as exc:
        compile_command.main(["--jobs", "0"])
    assert exc.value.code == 2
    assert "--jobs must be at least 1, got 0" in capsys.readouterr().err
