"""A finished job as plain tracking data (:class:`~tbexp.tracking.base.JobLog`) and as a local summary.

The runs a user compares carry everything that distinguishes them:

- the *case* run: the resolved config (params), the job's swept overrides in its name,
  and Fig. 4 as step-indexed metrics ``fig4/<metric>`` (means) and ``fig4/<metric>_std``,
  one step per grid angle with **step = the angle's mean input energy in µJ kg⁻¹ m⁻²**
  (1.0e-2 J kg⁻¹ m⁻² is step 10000), so MLflow's line charts draw Fig. 4 itself: the cases
  overlaid against input energy (set the x axis to log, as the paper's); the angle is the
  metric ``fig4/theta0_deg`` at the same steps;
- one *series* run per repeat: the same ``fig4/*`` metrics of that repeat over the grid;
  grouped by ``case`` (or a swept param) MLflow draws their mean with a min–max band;
- one *angle* run per angle: ``<metric>_mean/_std/_n``, params case, θ0, input energy and
  every swept override;
- one *test* run per test (child of its angle run).

The job's summary (rows, curve, overrides) is also written as ``tbexp_job.json`` into the
Hydra job folder: the sweep summary is built from these local files.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ...tracking.base import DatasetLog, JobLog, RunLog, csv_text

__all__ = ["FIG4_METRICS", "energy_step", "theta_step", "job_log", "job_summary", "label_of", "parse_overrides", "JOB_FILE",
           "print_views"]

FIG4_METRICS = ("bandwidth", "storage_time", "tb_product_normalized", "tb_product", "input_energy")
JOB_FILE = "tbexp_job.json"


def theta_step(theta0_deg: float) -> int:
    """θ0 in units of 0.01° (8.6° → 860): the step of an angle whose input energy is unknown.

    Parameters
    ----------
    theta0_deg : float
        The release angle (degrees).
    """
    return int(round(100.0 * float(theta0_deg)))


def energy_step(input_energy: float) -> int:
    """The MLflow step of a grid angle: its input energy in µJ kg⁻¹ m⁻² (1.0e-2 → 10000), at least 1.

    Parameters
    ----------
    input_energy : float
        The angle's input energy (J kg⁻¹ m⁻²).

    Examples
    --------
    >>> energy_step(1.0e-2), energy_step(4.3e-4)
    (10000, 430)
    """
    return max(1, int(round(1e6 * float(input_energy))))


def _angle_steps(rows) -> dict[float, int]:
    """θ0 → step: the angle's mean input energy (µJ kg⁻¹ m⁻²), or θ0 in 0.01° if it has none."""
    return {float(r["theta0_deg"]): (energy_step(r["input_energy_mean"]) if _finite(r.get("input_energy_mean"))
                                     else theta_step(r["theta0_deg"])) for r in rows}


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["case=case2", "case.barrier.restitution=0.5"]`` → ``{"case": "case2", "case.barrier.restitution": 0.5}``.

    Parameters
    ----------
    items : sequence of str
        Hydra overrides ``key=value`` (``+``/``~`` prefixes dropped); numbers become floats,
        anything else stays a string; items without ``=`` are skipped.
    """
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            continue
        k, v = item.split("=", 1)
        k = k.lstrip("+~")
        try:
            out[k] = float(v)
        except ValueError:
            out[k] = v
    return out


BOOKKEEPING = {"case", "runs_dir", "progress", "workers", "force", "study", "timeout"}


def _swept(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The overrides that distinguish a job besides its case (not bookkeeping, Hydra, tracking or figure keys)."""
    return {k: v for k, v in overrides.items()
            if k not in BOOKKEEPING and not k.startswith(("hydra", "tracking", "figures"))}


def label_of(case: str, overrides: Mapping[str, Any], keys: Sequence[str] | None = None) -> str:
    """A run name: the case and its swept values (``case2 restitution=0.5``).

    Parameters
    ----------
    case : str
        The case's name.
    overrides : mapping of str to Any
        The job's overrides (:func:`parse_overrides`).
    keys : sequence of str, optional
        The keys a multirun sweeps (only those are named); ``None`` outside a sweep (every
        distinguishing override is named).
    """
    sw = _swept(overrides)
    if keys is not None:
        sw = {k: v for k, v in sw.items() if k in keys}
    parts = [f"{k.split('.')[-1]}={v:g}" if isinstance(v, float) else f"{k.split('.')[-1]}={v}" for k, v in sw.items()]
    return " ".join([case, *parts])


def _dataset(study, results) -> DatasetLog:
    """The simulated-source spec, or the input files with their content hashes."""
    src = study.source
    fps = []
    for r in sorted(results, key=lambda r: (r.theta0_deg, r.repeat)):
        spec = next((s for s in _specs(study) if s.theta0_deg == r.theta0_deg and s.repeat == r.repeat), None)
        fps.append(dict(src.fingerprint(spec)) if spec is not None else {"key": r.key})
    digest = hashlib.sha256(json.dumps(fps, sort_keys=True, default=str).encode()).hexdigest()
    cfg = study.cfg["source"]
    name = cfg.get("name", "simulated")
    files = {str(r.info.get("path")): fp.get("file") for r, fp in zip(results, fps, strict=False) if r.info.get("path")}
    if files:
        root = str(cfg.get("root") or Path(next(iter(files))).parent)
        return DatasetLog(name=f"{name} {study.case}", digest=digest, source_type="local", source=root,
                          profile={"files": len(files), "sha256": files},
                          schema={"columns": ["t", "theta"], "unit": {"t": "s", "theta": "rad"}})
    spec = {"source": cfg, "case": study.cfg["case"], "seed": study.cfg.get("seed", 0),
            "repeats": study.cfg.get("repeats")}
    return DatasetLog(name=f"simulated {study.case}", digest=digest, source_type="code",
                      source=f"tbexp.sources.simulated:{study.case}",
                      profile={"tests": len(results), "angles_deg": study.cfg["case"].get("angles_deg"),
                               "spec": json.dumps(spec, default=str)[:4000]})


def _specs(study) -> list:
    cache = getattr(study, "_tbexp_specs", None)
    if cache is None:
        cache = study.source.tests()
        with contextlib.suppress(AttributeError):
            study._tbexp_specs = cache
    return cache


def job_log(outcome, *, overrides: Sequence[str], config_yaml: str, started: float, ended: float,  # noqa: C901
            figures: Mapping[str, Any] | None = None, hydra_dir: Path | None = None, log_tests: bool = True,
            sweep_run: str | None = None, extra_tags: Mapping[str, Any] | None = None,
            extra_params: Mapping[str, Any] | None = None, name_keys: Sequence[str] | None = None) -> JobLog:
    """The runs of a finished job as plain data (see the module docstring for the layout).

    Parameters
    ----------
    outcome : tbexp.experiment.run.runner.StudyOutcome
        The finished job.
    overrides : sequence of str
        The job's Hydra overrides.
    config_yaml : str
        The job's composed config (``config.yaml``).
    started, ended : float
        Wall-clock start and end of the job (Unix time, s).
    figures : mapping of str to bytes or callable, optional
        The case run's figures (PNG bytes, or factories returning them).
    hydra_dir : pathlib.Path, optional
        The job's ``.hydra`` folder, logged as artifacts.
    log_tests : bool
        Whether to write one run per test.
    sweep_run : str, optional
        The multirun's sweep run id.
    extra_tags, extra_params : mapping of str to Any, optional
        Added to the case run (the analysis plan's tags and parameters).
    name_keys : sequence of str, optional
        The swept keys that name the runs (:func:`label_of`).

    Returns
    -------
    tbexp.tracking.base.JobLog
        The case run first, then angle, series and test runs.
    """
    from ...tracking import TAG_COMPLETE, TAG_JOB_KEY, TAG_KIND, TAG_OUTCOME
    from ...tracking._mlflow import flatten
    from ..cache.results import results_table

    study = outcome.study
    c = study.cfg
    case = study.case
    ov = parse_overrides(overrides)
    swept = {k: (f"{v:g}" if isinstance(v, float) else str(v)) for k, v in _swept(ov).items()}
    label = label_of(case, ov, name_keys)
    common_tags = {"case": case, "job": label, "tbexp.case_run": "{case_run}", **({"tbexp.sweep_run": sweep_run} if sweep_run else {})}
    common_params = {"case": case, "source": c["source"].get("name", "simulated"), **swept}
    compute = {r.key: sum(v for k, v in r.timings.items() if k in ("load", "analysis", "figures"))
               for r in outcome.results}  # (the per-analyzer times are inside "analysis")

    root = RunLog(key="case", name=label, start_time=started, end_time=ended)
    root.tags = {TAG_KIND: "case", TAG_JOB_KEY: study.job_key, "case": case, "job": label, "source": common_params["source"],
                 "seed": c.get("seed", 0), "tbexp.code_version": study.analysis_key.get("code", ""),
                 "tbexp.overrides": json.dumps(list(overrides)), **(extra_tags or {})}
    root.tags.pop(TAG_COMPLETE, None)
    if getattr(outcome, "outcome_key", None):  # the case run's identity: a changed outcome replaces it
        root.tags[TAG_OUTCOME] = outcome.outcome_key
    root.params = {**flatten({k: v for k, v in c.items() if k != "hydra"}),
                   **{k: str(v) for k, v in (extra_params or {}).items()}}  # e.g. resolved analyzer parameters
    root.metrics = {"tests": len(outcome.results), "tests_failed": len(outcome.failed),
                    "tests_cached": outcome.cached}
    steps = _angle_steps(outcome.rows)
    for m in FIG4_METRICS:
        for stat, suffix in (("mean", ""), ("std", "_std")):
            pts = [(steps[float(r["theta0_deg"])], r[f"{m}_{stat}"]) for r in outcome.rows
                   if _finite(r.get(f"{m}_{stat}"))]
            if pts:
                root.series[f"fig4/{m}{suffix}"] = pts
    root.series["fig4/theta0_deg"] = [(steps[float(r["theta0_deg"])], float(r["theta0_deg"])) for r in outcome.rows]
    root.artifacts = {"config.yaml": config_yaml, "angles.csv": csv_text(outcome.rows),
                      "tests.csv": csv_text(results_table(outcome.results))}
    if outcome.curve:
        root.artifacts["curve.csv"] = csv_text(results_table(outcome.curve))
    if getattr(outcome, "curve_measured", None):
        root.artifacts["curve_measured.csv"] = csv_text(results_table(outcome.curve_measured))
    root.artifacts.update(dict(figures or {}))
    if hydra_dir is not None and hydra_dir.is_dir():
        for f in sorted(hydra_dir.glob("*.yaml")):
            root.artifacts[f"hydra/{f.name}"] = f.read_text()
    root.datasets = [_dataset(study, outcome.results)]
    runs = [root]

    by_angle: dict[float, list] = {}
    for r in outcome.results:
        by_angle.setdefault(r.theta0_deg, []).append(r)
    for row in outcome.rows:
        ang = row["theta0_deg"]
        tests = sorted(by_angle.get(ang, []), key=lambda r: r.repeat)
        akey = f"angle {ang:g}"
        arun = RunLog(key=akey, name=f"{label} θ0={ang:g}°", parent=None, start_time=started,
                      end_time=started + sum(compute.get(t.key, 0.0) for t in tests))
        arun.tags = {TAG_KIND: "angle", "theta0_deg": f"{ang:g}", **common_tags}
        arun.params = {**common_params, "theta0_deg": f"{ang:g}", "repeats": len(tests)}
        if _finite(row.get("input_energy_mean")):
            arun.params["input_energy"] = f"{row['input_energy_mean']:.6g}"
        arun.metrics = {k: float(v) for k, v in row.items() if _finite(v) and k != "theta0_deg"}
        arun.metrics["theta0_deg"] = float(ang)
        arun.artifacts = {"tests.csv": csv_text(results_table(tests))}
        for r in tests:
            for fname, png in r.figures.items():
                arun.artifacts[f"{fname}_{case}_{ang:g}deg.png"] = png
        runs.append(arun)
        if log_tests:
            for r in tests:
                t = RunLog(key=f"test {ang:g} {r.repeat}", name=f"{label} θ0={ang:g}° #{r.repeat + 1}", parent=akey,
                           start_time=started, end_time=started + compute.get(r.key, 0.0),
                           status="FINISHED" if r.ok else "FAILED")
                t.tags = {TAG_KIND: "test", "theta0_deg": f"{ang:g}", "repeat": r.repeat + 1, "ok": str(r.ok).lower(),
                          "tbexp.test_key": r.key, **common_tags}
                if r.errors:
                    t.tags["error"] = "; ".join(f"{k}: {v}" for k, v in r.errors.items())[:4900]
                info = {k: v for k, v in r.info.items() if _finite(v)}
                t.metrics = {**{k: v for k, v in r.metrics.items() if _finite(v)}, **info}
                if getattr(r, "tracebacks", None):  # the full traceback of each failure
                    t.artifacts = {"traceback.txt": "\n\n".join(r.tracebacks.values())}
                if r.info.get("sanity_warning"):
                    t.tags["sanity_warning"] = str(r.info["sanity_warning"])[:4900]
                runs.append(t)
    for k in sorted({r.repeat for r in outcome.results}):
        tests = [r for r in outcome.results if r.repeat == k]
        s = RunLog(key=f"series {k}", name=f"{label} repeat {k + 1}", start_time=started,
                   end_time=started + sum(compute.get(t.key, 0.0) for t in tests))
        s.tags = {TAG_KIND: "series", "repeat": k + 1, **common_tags}
        s.params = {**common_params, "repeat": k + 1}
        for m in FIG4_METRICS:  # at the angle's mean energy: the repeats of one angle share a step (bands)
            pts = [(steps.get(float(t.theta0_deg), theta_step(t.theta0_deg)), t.metrics[m])
                   for t in sorted(tests, key=lambda t: t.theta0_deg)
                   if t.ok and _finite(t.metrics.get(m))]  # a failed test is in no statistic, nor in a series
            if pts:
                s.series[f"fig4/{m}"] = pts
        s.series["fig4/theta0_deg"] = [(steps.get(float(t.theta0_deg), theta_step(t.theta0_deg)), float(t.theta0_deg))
                                       for t in sorted(tests, key=lambda t: t.theta0_deg)]
        runs.append(s)
    runs += _band_runs(outcome.rows, steps, label, common_tags, common_params)
    return JobLog(job_key=study.job_key, runs=runs)


def _band_runs(rows, steps: Mapping[float, int], label: str, common_tags: Mapping[str, Any],
               common_params: Mapping[str, Any]) -> list:
    """The job's two *band* runs: ``fig4/<metric>`` = mean + std and mean − std at every grid angle.

    Grouped by ``job`` with MLflow's *average* aggregation, a line chart of the pair draws the
    mean (their average) and a band from mean − std to mean + std (MLflow shades a group's
    min–max): Fig. 4's error bands, natively, with one legend entry per job.
    """
    from ...tracking import TAG_KIND

    out = []
    for sign, name in ((1.0, "mean+std"), (-1.0, "mean-std")):
        b = RunLog(key=f"band {name}", name=f"{label} {name}")
        b.tags = {TAG_KIND: "band", "band": name, **common_tags}
        b.params = {**common_params, "band": name}
        for m in FIG4_METRICS:
            pts = []
            for r in rows:
                mean, std = r.get(f"{m}_mean"), r.get(f"{m}_std")
                if _finite(mean):
                    pts.append((steps[float(r["theta0_deg"])], float(mean) + sign * (float(std) if _finite(std) else 0.0)))
            if pts:
                b.series[f"fig4/{m}"] = pts
        b.series["fig4/theta0_deg"] = [(steps[float(r["theta0_deg"])], float(r["theta0_deg"])) for r in rows]
        # the x axis against input energy: the angle's mean energy itself (the band's width is on y only)
        if any(_finite(r.get("input_energy_mean")) for r in rows):
            b.series["fig4/input_energy"] = [(steps[float(r["theta0_deg"])], float(r["input_energy_mean"]))
                                             for r in rows if _finite(r.get("input_energy_mean"))]
        out.append(b)
    return out


def job_summary(outcome, *, overrides: Sequence[str], run_id: str | None, sweep_run: str | None,
                name_keys: Sequence[str] | None = None) -> dict:
    """What the sweep summary needs of a job (written locally as ``tbexp_job.json``).

    Parameters
    ----------
    outcome, overrides : tbexp.experiment.run.runner.StudyOutcome, sequence of str
        As in :func:`job_log`.
    run_id : str, optional
        The case run's id.
    sweep_run : str, optional
        The multirun's sweep run id.
    name_keys : sequence of str, optional
        The swept keys that name the job (:func:`label_of`).

    Returns
    -------
    dict
        ``case``, ``label``, ``overrides``, ``run_id``, ``sweep_run``, ``job_key``, the
        per-angle ``rows`` and the model ``curve``.
    """
    from ..cache.results import results_table

    ov = parse_overrides(overrides)
    return {"case": outcome.study.case, "label": label_of(outcome.study.case, ov, name_keys), "overrides": ov,
            "run_id": run_id, "sweep_run": sweep_run, "job_key": outcome.study.job_key, "rows": outcome.rows,
            "curve": [dict(r) for r in results_table(outcome.curve)]}


def print_views(tracker, run_id: str, search: str, label: str) -> list[str]:
    """Save the UI views of a sweep (or a job) and print their links (the lines printed); a failure is one line.

    Parameters
    ----------
    tracker : tbexp.tracking.mlflow_tracker.MlflowTracker
        The tracker the runs are logged to.
    run_id : str
        The sweep's (or the job's) run.
    search : str
        The MLflow search filter of the views.
    label : str
        The views' name.
    """
    try:
        links = tracker.save_views(label, run_id, search)
    except Exception as exc:  # the runs are logged: the views are a convenience
        lines = [f"tbexp: MLflow UI views not saved ({type(exc).__name__}: {str(exc)[:300]})"]
    else:
        from ...tracking.views import ui_base_url

        serve = "" if tracker.uri.startswith(("http://", "https://")) else (
            f" (start it with: mlflow ui --backend-store-uri {tracker.uri} --host 127.0.0.1 --port 5000 --workers 1)")
        lines = [f"tbexp: MLflow UI at {ui_base_url(tracker.uri)}{serve}:"]
        lines += [f"  {name}: {link}" for name, link in links.items()]
    for line in lines:
        print(line)
    return lines
