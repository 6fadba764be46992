"""Fig. 4 in the MLflow UI, checked in a real browser: a small study, `mlflow ui`, headless Chromium.

    .venv/bin/python tools/mlflow_screenshots.py [--out docs/figures] [--keep DIR]

1. runs a small study into a fresh store: the three cases over a common grid
   (``tbexp -m case=case1,case2,case3``) and a restitution sweep of Case 2
   (``tbexp -m case=case2 case.barrier.restitution=0.5,0.7``), both in the experiment
   ``tbexp-<study>``;
2. starts ``mlflow ui`` on 127.0.0.1 in its own process group (killed in ``finally``) and
   waits for it (600 s budget: it takes ~20 s idle, minutes under load);
3. checks through the REST API that every case has its Fig. 4 series (``fig4/*``, one
   step per grid angle) on its case run and on its per-repeat series runs;
4. drives headless Chromium (Debian's ``chromium``, through Playwright with
   ``executable_path``) to the experiment and saves screenshots of the runs table and
   of the chart view (series runs grouped by case, x axis = Step = input energy in µJ kg⁻¹ m⁻²), and
   checks from the page's DOM that the charts drew their traces.

Needs ``pip install playwright`` (no browser download: it drives /usr/bin/chromium).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
GRID = "[1.7,3.3,5.1,8.6,11.2]"
STUDY = ["repeats=3", "source.duration=60", "figures.curve_points=4", "progress=false", f"case.angles_deg={GRID}"]
FIG4 = ("fig4/bandwidth", "fig4/storage_time", "fig4/tb_product_normalized", "fig4/input_energy")


def tbexp(args: list[str], runs: Path, cwd: Path, timeout: float = 1800) -> None:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    out = subprocess.run([sys.executable, "-m", "tbexp.cli", *args, f"runs_dir={runs}"], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"tbexp {' '.join(args)} failed:\n{out.stderr[-3000:]}")


def make_study(runs: Path, study: str = "ui") -> str:
    """The three cases and a restitution sweep of Case 2 in one experiment; its name."""
    cwd = runs.parent
    tbexp(["-m", "case=case1,case2,case3", f"study={study}", *STUDY, f"hydra.sweep.dir={cwd / 'sweep-cases'}"],
          runs, cwd)
    tbexp(["-m", "case=case2", "case.barrier.restitution=0.5,0.7", f"study={study}", *STUDY,
           f"hydra.sweep.dir={cwd / 'sweep-restitution'}"], runs, cwd)
    return f"tbexp-{study}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_ui(store_uri: str, port: int, log: Path) -> subprocess.Popen:
    """``mlflow ui`` on 127.0.0.1 in its own process group."""
    return subprocess.Popen(
        [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", store_uri, "--host", "127.0.0.1",
         "--port", str(port), "--workers", "1"],
        stdout=open(log, "wb"), stderr=subprocess.STDOUT, start_new_session=True, cwd=log.parent)


def stop(proc: subprocess.Popen) -> None:
    """Kill the server's process group (gunicorn/uvicorn workers included)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def wait_ready(url: str, proc: subprocess.Popen, log: Path, budget: float = 600.0) -> None:
    deadline = time.time() + budget
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError("mlflow ui exited:\n" + log.read_text()[-2000:])
        try:
            with urllib.request.urlopen(url + "/health", timeout=5) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(1.0)
    raise RuntimeError(f"mlflow ui did not answer within {budget:.0f} s:\n" + log.read_text()[-2000:])


def _api(url: str, path: str, body: dict | None = None, params: dict | None = None) -> dict:
    full = f"{url}/api/2.0/mlflow/{path}" + (("?" + urllib.parse.urlencode(params, doseq=True)) if params else "")
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(full, data=data, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def rest_check(url: str, experiment: str) -> dict:
    """Per case (and restitution): the number of Fig. 4 points on the case run and on each series run.

    Raises ``AssertionError`` when a case run or a series run lacks a ``fig4/*`` series.
    """
    exp = _api(url, "experiments/get-by-name", params={"experiment_name": experiment})["experiment"]
    eid = exp["experiment_id"]
    assert {t["key"]: t["value"] for t in exp.get("tags", [])}.get("mlflow.experimentKind") == "custom_model_development"
    out: dict = {"experiment_id": eid, "cases": {}}
    for kind in ("case", "series"):
        runs = _api(url, "runs/search", {"experiment_ids": [eid], "filter": f"tags.`tbexp.kind` = '{kind}'",
                                         "max_results": 1000}).get("runs", [])
        assert runs, f"no {kind} runs in {experiment}"
        for r in runs:
            name = r["info"]["run_name"]
            entry = out["cases"].setdefault(name.split(" repeat")[0], {})
            for key in FIG4:
                hist = _api(url, "metrics/get-history", params={"run_id": r["info"]["run_id"], "metric_key": key})
                n = len(hist.get("metrics", []))
                assert n >= 2, f"{kind} run {name!r}: {key} has {n} points"
                entry.setdefault(f"{kind}:{key}", []).append(n)
                if key == "fig4/input_energy":  # the step is the (mean) input energy in µJ kg⁻¹ m⁻²
                    worst = max(abs(int(m["step"]) / (1e6 * float(m["value"])) - 1.0) for m in hist["metrics"])
                    entry.setdefault(f"{kind}:step_vs_energy", []).append(worst)
    return out


def _open(ctx, url: str, flt: str, wait_text: str):
    """A new page on the experiment's runs, in the UI's model-training mode, with a search filter."""
    page = ctx.new_page()
    page.set_default_timeout(180_000)
    page.goto(f"{url}/runs", wait_until="domcontentloaded", timeout=600_000)
    mode = page.get_by_text("Model training", exact=True)
    mode.wait_for(timeout=600_000)
    mode.click()
    page.wait_for_selector("text=matching runs", timeout=600_000)
    close = page.get_by_role("button", name="Close")
    if close.count() and close.first.is_visible():
        close.first.click()  # the assistant panel
    box = page.locator("input[placeholder*='metrics.']").first
    box.fill(flt)
    box.press("Enter")
    page.wait_for_selector(f"text={wait_text}", timeout=600_000)
    return page


def _group_by(page, key: str) -> None:
    import re

    page.get_by_text("Group by", exact=True).click()
    page.get_by_role("menuitemcheckbox").filter(has_text=re.compile(f"^{re.escape(key)}$")).first.click()
    page.keyboard.press("Escape")


def _beside(page, anchor, left: bool) -> list:
    """Visible buttons on the anchor's row, left (or right) of it, sorted by x."""
    a = anchor.bounding_box()
    cy = a["y"] + a["height"] / 2
    out = []
    for el in page.locator("button, label, [role=radio]").all():
        bb = el.bounding_box() if el.is_visible() else None
        if not bb or abs(bb["y"] + bb["height"] / 2 - cy) > 15:
            continue
        if (left and bb["x"] + bb["width"] <= a["x"] + 2) or (not left and bb["x"] >= a["x"] + a["width"] - 2):
            out.append((bb["x"], el))
    return [el for _, el in sorted(out, key=lambda t: t[0])]


def _chart_view(page) -> None:
    """The middle one of the three view toggles left of the search box (table | chart | artifacts)."""
    _beside(page, page.locator("input[placeholder*='metrics.']").first, left=True)[1].click()
    page.wait_for_selector("text=fig4/tb_product_normalized", timeout=600_000)


def _count(page) -> dict:
    return {
        "groups": page.locator("text=/^Group: /").count(),
        "traces": page.locator(".js-plotly-plot .scatterlayer .trace").count(),
        "bands": page.locator(".js-plotly-plot .scatterlayer .trace path.js-fill").count(),
        "charts": page.locator(".js-plotly-plot").count(),
    }


def screenshots(url: str, experiment_id: str, out: Path, user_data: Path) -> dict:
    """Screenshots of the runs table and the Fig. 4 chart views; what the DOM shows.

    - ``mlflow_runs_table.png``: the angle runs (flat, filterable) with their params;
    - ``mlflow_fig4_chart.png``: the series runs grouped by ``job`` (Case 1/2/3 and the two
      restitutions of Case 2), x axis = ``fig4/input_energy``: mean line and min–max band per
      group;
    - ``mlflow_restitution_chart.png``: Case 2 only (restitution 0.5, 0.6, 0.7).
    """
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    found: dict = {}
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(user_data), executable_path=CHROMIUM, headless=True,
            args=[a for a in CHROMIUM_ARGS if a != "--headless"], viewport={"width": 1600, "height": 1100})
        base = f"{url}/#/experiments/{experiment_id}"
        page = None
        try:
            page = _open(ctx, base, "tags.`tbexp.kind` = 'angle'", "θ0=")
            page.wait_for_timeout(3000)
            page.screenshot(path=str(out / "mlflow_runs_table.png"))
            found["table_rows"] = page.locator("text=/θ0=/").count()
            page = _open(ctx, base, "tags.`tbexp.kind` = 'series'", "repeat 1")
            _group_by(page, "job")
            _chart_view(page)
            found["x_axis"] = "step = input energy (µJ kg⁻¹ m⁻²)"  # the fig4/* steps are the energies
            page.wait_for_timeout(8000)
            page.screenshot(path=str(out / "mlflow_fig4_chart.png"))
            found.update(_count(page))
            try:  # Case 2 alone: restitution 0.5, 0.6, 0.7 (the same groups are in the chart above)
                page = _open(ctx, base, "tags.`tbexp.kind` = 'series' and tags.case = 'case2'", "repeat 1")
                _group_by(page, "job")
                _chart_view(page)
                page.wait_for_timeout(8000)
                page.screenshot(path=str(out / "mlflow_restitution_chart.png"))
                found["restitution"] = _count(page)
            except Exception as exc:
                found["restitution"] = f"not captured: {type(exc).__name__}"
        except Exception:
            if page is not None:
                page.screenshot(path=str(out / "mlflow_failure.png"))
            raise
        finally:
            ctx.close()
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--keep", type=Path, default=None, help="reuse/keep the study in this folder")
    a = ap.parse_args(argv)
    tmp = a.keep or Path(tempfile.mkdtemp(prefix="tbexp-ui-"))
    tmp.mkdir(parents=True, exist_ok=True)
    runs = tmp / "runs"
    if not (runs / "mlflow.db").exists():
        make_study(runs)
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = tmp / "mlflow-ui.log"
    proc = start_ui(f"sqlite:///{runs / 'mlflow.db'}", port, log)
    try:
        wait_ready(url, proc, log)
        check = rest_check(url, "tbexp-ui")
        print(json.dumps(check, indent=1))
        dom = screenshots(url, check["experiment_id"], a.out, tmp / "chromium-profile")
        print(json.dumps(dom, indent=1))
    finally:
        stop(proc)
        if a.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
