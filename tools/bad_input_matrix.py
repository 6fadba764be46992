"""The bad-input and fault matrix of issue 27: each kind through the real ``tbexp`` command, classified.

For every kind: the exit code (and whether it is the one documented), whether it was refused
before the first test (nothing cached, no run logged), whether its error is clear (one line per
problem, no traceback, no ``internal error``), and what the store holds afterwards (runs left
RUNNING, test runs logged twice, tests lost: cached but not logged after a successful run).

Run as root to include the tmpfs faults (read-only, full disk); they are skipped otherwise::

    PYTHONPATH=$PWD:$PWD/tests python tools/bad_input_matrix.py [--out matrix.json]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOB = ["case=case2", "case.angles_deg=[8.6]", "repeats=2", "source.duration=40", "figures.curve_points=2",
       "figures.enabled=false", "progress=false", "tracking.experiment=matrix"]
CONFIG = ["source.duration=-1", "source.rate=0", "source.duration=nan", "source.settle=-1",
          "source.noise.angle_deg=-0.1", "source.cutoff=0", "source.order=0", "repeats=0", "workers=0", "timeout=-5",
          "figures.dpi=0", "tracking.batch_size=5000", "source.duratoin=5", "analyzers.run=[bandwith]",
          "case.angles_deg=[0]", "case.name=../../x", "case=nosuch", "tracking.experiment=a/b",
          "analyzers.params.wavelet.fmin=0.2", "case.angles_deg=[3.3,-3.3]"]


def env(tmp: Path, **extra) -> dict:
    e = dict(os.environ)
    e.pop("MLFLOW_TRACKING_URI", None)
    site = tmp / "site"
    if not site.exists():
        d = site / "tbexp_fixtures-0.9.dist-info"
        d.mkdir(parents=True)
        (d / "METADATA").write_text("Metadata-Version: 2.1\nName: tbexp-fixtures\nVersion: 0.9\n")
        names = ("always_fails", "swallows", "flaky", "unlocks_omega", "pokes_memory")
        (d / "entry_points.txt").write_text("[tbexp.analyzers]\n" + "".join(
            f"{n} = fixtures.plugin_analyzers:{n}\n" for n in names))
    e["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT / "tests"), str(ROOT)])
    e.update(extra)
    return e


def tbexp(args, cwd: Path, **extra):
    return subprocess.run([sys.executable, "-m", "tbexp.cli", *args], cwd=cwd, env=env(cwd, **extra),
                          capture_output=True, text=True, timeout=1200)


def store_state(runs: Path, uri: str | None = None) -> dict:
    db = Path(uri[len("sqlite:///"):]) if uri else runs / "mlflow.db"
    out = {"running": 0, "duplicated": 0, "test_runs": 0}
    if not db.exists() or db.stat().st_size == 0:
        return out
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        rows = con.execute("SELECT r.status, r.lifecycle_stage, k.value, c.value FROM runs r "
                           "LEFT JOIN tags k ON k.run_uuid = r.run_uuid AND k.key = 'tbexp.kind' "
                           "LEFT JOIN tags c ON c.run_uuid = r.run_uuid AND c.key = 'tbexp.test_key'").fetchall()
        con.close()
    except sqlite3.Error:
        return out
    out["running"] = sum(st == "RUNNING" for st, *_ in rows)
    keys = Counter(tk for st, life, kind, tk in rows if kind == "test" and life == "active")
    out["test_runs"] = sum(keys.values())
    out["duplicated"] = sum(n - 1 for n in keys.values() if n > 1)
    return out


def cached(runs: Path) -> int:
    return len(list((runs / "cache" / "tests").glob("*/*/result.json")))


def clear(out) -> bool:
    text = out.stdout + out.stderr
    return "Traceback" not in text and "internal error" not in text and any(
        ln.startswith(("tbexp: error:", "tbexp: skipped")) or " error: " in ln for ln in text.splitlines())


def mount(path: Path, opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    return os.geteuid() == 0 and subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)],
                                                capture_output=True).returncode == 0


def fill(d: Path) -> None:
    with open(d / "filler", "wb", buffering=0) as fh:
        for size in (65536, 512, 1):
            try:
                while True:
                    fh.write(b"\0" * size)
            except OSError:
                pass


def row(kind, out, want, runs, *, upfront_expected=True, uri=None, extra=None):
    st = store_state(runs, uri)
    r = {"kind": kind, "code": out.returncode, "expected": want, "code_right": out.returncode in (
        want if isinstance(want, tuple) else (want,)),
         "refused_up_front": cached(runs) == 0 and st["test_runs"] == 0, "up_front_expected": upfront_expected,
         "one_line": clear(out) if out.returncode not in (0, 3) else True, **st, **(extra or {})}
    print(json.dumps(r), flush=True)
    return r


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        for i, ov in enumerate(CONFIG):
            d = tmp / f"c{i}"
            d.mkdir()
            out = tbexp([*JOB, ov, f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"], d)
            rows.append(row(f"config {ov}", out, 2, d / "runs"))
        d = tmp / "uri"
        d.mkdir()
        out = tbexp([*JOB, f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"], d, MLFLOW_TRACKING_URI="garbage://x")
        rows.append(row("MLFLOW_TRACKING_URI=garbage://x", out, 2, d / "runs"))
        for name, content in (("empty mlflow.db", b""), ("foreign mlflow.db", b"not a database at all" * 100)):
            d = tmp / name.replace(" ", "_")
            (d / "runs").mkdir(parents=True)
            (d / "runs" / "mlflow.db").write_bytes(content)
            out = tbexp([*JOB, f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"], d)
            rows.append(row(name, out, 2, d / "runs"))
        if os.geteuid() == 0:
            d = tmp / "ro"
            if mount(d / "m", "ro,size=1m"):
                out = tbexp([*JOB, f"runs_dir={d / 'm' / 'runs'}"], d)
                rows.append(row("read-only runs_dir", out, 2, d / "m" / "runs"))
                subprocess.run(["umount", "-l", str(d / "m")])
            d = tmp / "full"
            if mount(d / "m", "size=256k"):
                fill(d / "m")
                out = tbexp([*JOB, f"runs_dir={d / 'm' / 'runs'}"], d)
                rows.append(row("full disk at job start", out, 2, d / "m" / "runs"))
                subprocess.run(["umount", "-l", str(d / "m")])
            d = tmp / "storefull"
            if mount(d / "m", "size=64k"):
                uri = f"sqlite:///{d / 'm' / 'mlflow.db'}"
                out = tbexp([*JOB, f"tracking.uri={uri}", f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"], d)
                left = sorted(p.name for p in (d / "m").iterdir())
                rows.append(row("full disk at store creation", out, 2, d / "runs", uri=uri,
                                extra={"half_store_left": bool(left)}))
                subprocess.run(["umount", "-l", str(d / "m")])
        # runs that do work: the exit code, then the store's invariants
        d = tmp / "fails"
        d.mkdir()
        out = tbexp([*JOB, "analyzers.run=[always_fails,bandwidth]", f"runs_dir={d / 'runs'}",
                     f"hydra.run.dir={d / 'h'}"], d)
        rows.append(row("a plugin that raises", out, 3, d / "runs", upfront_expected=False))
        d = tmp / "swallows"
        d.mkdir()
        out = tbexp([*JOB, "repeats=1", "analyzers.run=[swallows]", "timeout=3", f"runs_dir={d / 'runs'}",
                     f"hydra.run.dir={d / 'h'}"], d)
        rows.append(row("a plugin swallowing the timeout (timeout=3, 15 s hang)", out, 3, d / "runs",
                        upfront_expected=False))
        d = tmp / "unlocks"
        d.mkdir()
        out = tbexp([*JOB, "analyzers.run=[unlocks_omega,bandwidth]", f"runs_dir={d / 'runs'}",
                     f"hydra.run.dir={d / 'h'}"], d)
        rows.append(row("a plugin making its input writable", out, 3, d / "runs", upfront_expected=False))
        d = tmp / "retry"
        d.mkdir()
        marker = d / "marker"
        marker.write_text("")
        args = [*JOB, "analyzers.run=[flaky]", f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"]
        tbexp(args, d, FLAKY_MARKER=str(marker))
        marker.unlink()
        out = tbexp([*args, "retry_failed=true"], d, FLAKY_MARKER=str(marker))
        check = tbexp(["store", "check", "--runs-dir", str(d / "runs")], d)
        rows.append(row("a retry that changes the outcome", out, 0, d / "runs", upfront_expected=False,
                        extra={"store_check_code": check.returncode}))
        d = tmp / "kill9"
        d.mkdir()
        args = [*JOB, "repeats=4", "case.angles_deg=[3.3,8.6]", f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"]
        p = subprocess.Popen([sys.executable, "-m", "tbexp.cli", *args], cwd=d, env=env(d), start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.monotonic() + 600
        while cached(d / "runs") < 1 and p.poll() is None and time.monotonic() < end:
            time.sleep(0.1)
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        out = tbexp(args, d)
        rows.append(row("kill -9, then the same command", out, 0, d / "runs", upfront_expected=False))
        d = tmp / "twice"
        d.mkdir()
        cmd = [sys.executable, "-m", "tbexp.cli", "-m", *JOB, "case.angles_deg=[3.3,8.6]", "seed=0,1",
               f"runs_dir={d / 'runs'}"]
        ps = [subprocess.Popen(cmd, cwd=d, env=env(d), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True) for _ in range(2)]
        outs = [q.communicate(timeout=1200) for q in ps]
        for q, (so, se) in zip(ps, outs, strict=True):
            res = subprocess.CompletedProcess(cmd, q.returncode, so, se)
            rows.append(row("two identical sweeps at once (one of them)", res, (0, 5), d / "runs",
                            upfront_expected=False, extra={"logged_case_runs": store_state(d / "runs")["test_runs"]}))
    n = len(rows)
    summary = {
        "kinds": n,
        "refused_up_front": sum(r["refused_up_front"] for r in rows if r["up_front_expected"]),
        "meant_to_be_refused": sum(r["up_front_expected"] for r in rows),
        "clear_one_liners": sum(r["one_line"] for r in rows),
        "exit_codes_right": sum(r["code_right"] for r in rows),
        "runs_left_running": sum(r["running"] for r in rows),
        "test_runs_duplicated": sum(r["duplicated"] for r in rows),
        "half_stores_left": sum(bool(r.get("half_store_left")) for r in rows),
    }
    print(json.dumps(summary, indent=1))
    if a.out:
        Path(a.out).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
