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
import contextlib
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


def tbexp(args: list[str], runs: Path, cwd: Path, timeout: float = 1800) -> str:
    """Run ``tbexp`` on ``runs``; its stdout (the printed links)."""
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    out = subprocess.run([sys.executable, "-m", "tbexp.cli", *args, f"runs_dir={runs}"], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"tbexp {' '.join(args)} failed:\n{out.stderr[-3000:]}")
    return out.stdout


def printed_links(stdout: str) -> dict[str, str]:
    """``{view name: link}`` from the lines ``  <name>: http://…`` that a sweep prints at its end."""
    out = {}
    for line in stdout.splitlines():
        name, sep, link = line.strip().partition(": http")
        if sep and line.startswith("  "):
            out[name] = "http" + link
    return out


def make_study(runs: Path, study: str = "ui") -> tuple[str, dict[str, dict[str, str]]]:
    """The three cases and a restitution sweep of Case 2 in one experiment; its name and each sweep's links."""
    cwd = runs.parent
    links = {}
    if (cwd / "links.json").exists():
        return f"tbexp-{study}", json.loads((cwd / "links.json").read_text())
    links["cases"] = printed_links(tbexp(["-m", "case=case1,case2,case3", f"study={study}", *STUDY,
                                          f"hydra.sweep.dir={cwd / 'sweep-cases'}"], runs, cwd))
    links["restitution"] = printed_links(tbexp(["-m", "case=case2", "case.barrier.restitution=0.5,0.7",
                                                f"study={study}", *STUDY, f"hydra.sweep.dir={cwd / 'sweep-restitution'}"],
                                               runs, cwd))
    (cwd / "links.json").write_text(json.dumps(links, indent=1, ensure_ascii=False))
    return f"tbexp-{study}", links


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
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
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


#: What a line chart shows, read from its Plotly element: the x axis type, and per trace its name,
#: fill (a band is a trace filled to its neighbour) and points.
_PLOTS_JS = """() => Array.from(document.querySelectorAll('.js-plotly-plot')).map(el => {
  let card = el;
  for (let i = 0; i < 12 && card.parentElement; i++) {
    card = card.parentElement;
    if (card.innerText && card.innerText.includes(' (fig4/') && card.querySelector('[title]')) break;
  }
  const title = card.querySelector('[title]') ? card.querySelector('[title]').getAttribute('title') : '';
  const scroller = e => { for (let p = e.parentElement; p; p = p.parentElement) {
      const o = getComputedStyle(p).overflowY; if (o === 'auto' || o === 'scroll' || o === 'hidden') return p; }
    return null; };
  const legend = Array.from(card.querySelectorAll('span, div')).filter(e => e.children.length === 0
      && / \\(fig4\\//.test(e.innerText || '')).map(e => {
    const r = e.getBoundingClientRect(), s = scroller(e), b = s ? s.getBoundingClientRect() : r;
    return {label: e.innerText.trim(), shown: r.height > 0 && r.top >= b.top - 1 && r.bottom <= b.bottom + 1};
  });
  const fl = el._fullLayout || {};
  const box = el.getBoundingClientRect();
  return {title, xtype: fl.xaxis ? fl.xaxis.type : null,
          xtitle: fl.xaxis && fl.xaxis.title ? fl.xaxis.title.text : null, visible: box.width > 0 && box.height > 0,
          legend,
          traces: (el.data || []).map(t => ({name: t.name || '', fill: t.fill || 'none', n: (t.x || []).length,
                                            x: Array.from(t.x || []), y: Array.from(t.y || [])}))};
})"""


def case_means(url: str, experiment_id: str) -> dict:
    """``{job: {fig4/<metric>: {step: (mean, std)}}}`` from the case runs' ``fig4/<metric>`` and ``_std`` series."""
    runs = _api(url, "runs/search", {"experiment_ids": [experiment_id], "filter": "tags.`tbexp.kind` = 'case'",
                                     "max_results": 1000}).get("runs", [])
    out: dict = {}
    for r in runs:
        job = {t["key"]: t["value"] for t in r["data"].get("tags", [])}.get("job", r["info"]["run_name"])
        for key in FIG4[:3]:
            hist = {}
            for suffix in ("", "_std"):
                got = _api(url, "metrics/get-history", params={"run_id": r["info"]["run_id"], "metric_key": key + suffix})
                hist[suffix] = {int(m["step"]): float(m["value"]) for m in got.get("metrics", [])}
            out.setdefault(job, {})[key] = {s: (v, hist["_std"].get(s, 0.0)) for s, v in hist[""].items()}
    return out


def _local(link: str, url: str) -> str:
    """The printed link (``mlflow ui``'s default address) on the server the check started."""
    parts = urllib.parse.urlsplit(link)
    return url.rstrip("/") + link[len(f"{parts.scheme}://{parts.netloc}"):]


def workflow_mode(page) -> dict:
    """Which mode the UI shows, read from its GenAI / Model-training switch (top left) and the sidebar.

    The switch (``mlflow.sidebar.workflow_switch`` in 3.18) slides a highlight under the chosen
    option: 39 % of its width under *GenAI* on the left, 67 % under *Model training* (shifted
    right). ``highlight`` is its width fraction and ``shifted`` whether it is moved right.
    """
    return page.evaluate("""() => {
      const btn = Array.from(document.querySelectorAll('[role=button]'))
        .find(e => (e.innerText || '').trim() === 'Model training');
      let highlight = null, shifted = null;
      if (btn) {
        const box = btn.parentElement, h = box.firstElementChild;
        highlight = h.getBoundingClientRect().width / box.getBoundingClientRect().width;
        shifted = h.getBoundingClientRect().left > box.getBoundingClientRect().left + 5;
      }
      const nav = Array.from(document.querySelectorAll('a')).map(a => (a.innerText || '').trim()).filter(t => t);
      return {highlight, shifted, stored: window.localStorage.getItem('mlflow.workflowType_v1'), nav};
    }""")


def open_view(ctx, link: str, url: str, wait_text: str):
    """A new page on a printed link: no click, no typing."""
    page = ctx.new_page()
    page.set_default_timeout(600_000)
    page.goto(_local(link, url), wait_until="domcontentloaded", timeout=600_000)
    page.wait_for_selector(f"text={wait_text}", timeout=600_000)
    close = page.get_by_role("button", name="Close")
    if close.count() and close.first.is_visible():
        close.first.click()  # the assistant panel, if it opens
    return page


def plots(page, want: int, x_title: str | None = None, budget_ms: int = 600_000) -> list[dict]:
    """The drawn line charts (with ``x_title`` as their x axis' title, if given), once ``want`` are drawn.

    MLflow draws a chart card only when it is scrolled into view: the caller scrolls first.
    """
    def drawn():
        got = [p for p in page.evaluate(_PLOTS_JS) if p["traces"] and p["visible"]]
        return [p for p in got if x_title is None or p["xtitle"] == x_title]

    deadline = time.time() + budget_ms / 1000
    got: list[dict] = []
    while time.time() < deadline:
        got = drawn()
        if len(got) >= want:
            page.wait_for_timeout(3000)  # the last traces and the legends
            return drawn()
        page.wait_for_timeout(2000)
    return got


def _scroll_to(page, text: str) -> None:
    """Scroll (no click) until the section titled ``text`` is at the top of the charts."""
    page.get_by_text(text, exact=False).first.evaluate("e => e.scrollIntoView({block: 'start'})")
    page.wait_for_timeout(1500)


def screenshots(url: str, links: dict[str, dict[str, str]], out: Path, user_data: Path) -> dict:
    """Open the printed links in a fresh profile, read their charts and table, save screenshots.

    - ``mlflow_fig4_energy.png``: the cases sweep's Fig. 4 link as it opens (against input energy, log x);
    - ``mlflow_fig4_theta0.png``: the same page scrolled to its θ0 section (a scroll, no click);
    - ``mlflow_restitution.png``: the restitution sweep's Fig. 4 link (0.5 and 0.7 on one chart);
    - ``mlflow_angles_table.png``: the cases sweep's angle-table link.

    Returns what the pages showed: ``mode`` (:func:`workflow_mode`), ``genai_page`` (the GenAI
    placeholder's count), the charts (``energy``, ``theta0``, ``restitution``: :data:`_PLOTS_JS`)
    and the table's ``table_headers`` and ``table_rows``.
    """
    from playwright.sync_api import sync_playwright

    from tbexp.tracking.views import ENERGY_SECTION, THETA_SECTION

    out.mkdir(parents=True, exist_ok=True)
    found: dict = {}
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(user_data), executable_path=CHROMIUM, headless=True,
            args=[a for a in CHROMIUM_ARGS if a != "--headless"], viewport={"width": 1500, "height": 1650})
        page = None
        try:
            fig4 = next(v for k, v in links["cases"].items() if k.startswith("Fig. 4"))
            page = open_view(ctx, fig4, url, ENERGY_SECTION[:40])
            found["mode"] = workflow_mode(page)
            found["genai_page"] = page.locator("text=/Send your first trace/i").count()
            found["energy"] = plots(page, 3, "Step")
            page.screenshot(path=str(out / "mlflow_fig4_energy.png"))
            _scroll_to(page, THETA_SECTION[:30])
            found["theta0"] = plots(page, 3, "fig4/theta0_deg")
            page.screenshot(path=str(out / "mlflow_fig4_theta0.png"))
            rest = next(v for k, v in links["restitution"].items() if k.startswith("Fig. 4"))
            page = open_view(ctx, rest, url, ENERGY_SECTION[:40])
            found["restitution"] = plots(page, 3, "Step")
            page.screenshot(path=str(out / "mlflow_restitution.png"))
            angles = next(v for k, v in links["cases"].items() if k.startswith("angles"))
            page = open_view(ctx, angles, url, "θ0=")
            page.wait_for_timeout(4000)
            found["table_headers"] = page.evaluate(
                "() => Array.from(document.querySelectorAll('.ag-header-cell'))"
                ".map(e => (e.innerText || '').trim() || e.getAttribute('col-id') || '')")
            found["table_rows"] = page.locator("text=/θ0=/").count()
            page.screenshot(path=str(out / "mlflow_angles_table.png"))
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
    experiment, links = make_study(runs)
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    log = tmp / "mlflow-ui.log"
    proc = start_ui(f"sqlite:///{runs / 'mlflow.db'}", port, log)
    try:
        wait_ready(url, proc, log)
        check = rest_check(url, experiment)
        print(json.dumps(check, indent=1))
        profile = Path(tempfile.mkdtemp(prefix="chromium-profile-", dir=tmp))  # fresh: nothing remembered
        dom = screenshots(url, links, a.out, profile)
        (tmp / "dom.json").write_text(json.dumps(dom, indent=1, ensure_ascii=False))
        print(json.dumps({k: v for k, v in dom.items() if k not in ("energy", "theta0", "restitution")}, indent=1,
                         ensure_ascii=False))
    finally:
        stop(proc)
        if a.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
