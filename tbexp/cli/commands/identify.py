"""Command line: identify the model of your rig from a video, a csv file or a simulation.

    tbexp identify --csv FILE | --video FILE | --simulate case1:6
        [--validate SOURCE] [--restitution SOURCE] [--out-case conf/case/mycase.yaml]
        [--tracking-uri URI] [--fit-offset] [--figures DIR]

A SOURCE for ``--validate``/``--restitution`` is a ``.csv`` file, a video file, or
``caseN:ANGLE`` (simulated). Simulated records get ``--noise-deg`` rms Gaussian noise on θ
(default 0.005°, fixed ``--seed``) and θ', θ'' recomputed by the measurement chain.
The I/O (and the study's loading of a test, :func:`study_test`) lives here, in the command;
the science is in :mod:`tbexp.identify` (``fit``, ``goodness``,
``restitution``, ``export``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ...errors import ConfigError, TbexpError
from ...model.apparatus import FRAME_RATE, LENGTH
from ...tracking.artifacts import FIGURE_DPI

VIDEO_EXT = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv"}


def _simulated(spec: str, *, noise_deg: float, seed: int, duration: float, rate: float):
    from ...identify.response import noisy_simulation

    try:
        case, angle = spec.split(":")
        angle_deg = float(angle)
    except ValueError as exc:
        raise ConfigError(f"--simulate expects CASE:ANGLE_DEG (e.g. case1:6), got {spec!r}") from exc
    return noisy_simulation(case, angle_deg, duration=duration, rate=rate, noise_deg=noise_deg, seed=seed)


def _read_csv(path: str, length: float):
    from ...sources.csvfile import read_csv_record

    return read_csv_record(path, length=length)


def _read_video(path: str, length: float):
    from ...sources.video import track_video

    return track_video(path, length=length)


def study_test(test_id: str, overrides: list[str]):
    """One test of a study, loaded exactly as the runner does (same config, seed and source).

    ``test_id`` is the runner's ``case/<angle>deg/repNN`` (as in ``tests.csv`` and MLflow);
    ``overrides`` are the study's Hydra overrides (``source=video source.root=DIR`` …).
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ...experiment.config.schema import register_schemas
    from ...experiment.run.study import prepare
    from ...model.cases import conf_dir

    case = test_id.split("/", 1)[0]
    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        cfg = compose(config_name="config", overrides=[f"case={case}", *overrides])
    study = prepare(cfg)
    for spec in study.source.tests():
        if spec.test_id == test_id:
            return study.source.load(spec)
    known = ", ".join(s.test_id for s in study.source.tests()[:6])
    raise ConfigError(f"--study-test: no test {test_id!r} in this study (e.g. {known}, …)")


def load_source(spec: str, args, *, seed_offset: int = 0):
    """A record from a csv path, a video path or ``caseN:ANGLE``."""
    if ":" in spec and not os.path.exists(spec) and spec.split(":")[0].startswith("case"):
        return _simulated(spec, noise_deg=args.noise_deg, seed=args.seed + seed_offset, duration=args.duration, rate=args.rate)
    ext = Path(spec).suffix.lower()
    if ext in VIDEO_EXT:
        return _read_video(spec, args.length)
    return _read_csv(spec, args.length)


def _fmt(name, val, sd, unit):
    rel = abs(sd / val) * 100 if val else float("inf")
    return f"  {name:8s} = {val:.6g} ± {sd:.2g} {unit}  ({rel:.3g} %)"


def cmd_identify(args) -> int:
    from ...identify import case_yaml, goodness_of_fit, identify
    from ...identify.figures import fit_figure, restitution_figure, validation_figure

    sources = [s for s in (args.csv, args.video, args.simulate, args.study_test) if s]
    if len(sources) != 1:
        raise ConfigError("give exactly one of --csv, --video, --simulate, --study-test")
    if args.study_test:
        rec, label = study_test(args.study_test, list(args.override or [])), f"study:{args.study_test}"
    elif args.csv:
        rec, label = _read_csv(args.csv, args.length), f"csv:{args.csv}"
    elif args.video:
        rec, label = _read_video(args.video, args.length), f"video:{args.video}"
    else:
        rec = _simulated(args.simulate, noise_deg=args.noise_deg, seed=args.seed, duration=args.duration, rate=args.rate)
        label = f"simulate:{args.simulate}"
    try:
        ident = identify(rec, fit_offset=args.fit_offset, model=args.model)
    except ValueError as exc:
        print(f"identification failed: {exc}", file=sys.stderr)
        return 2
    print(f"identified from {label} (window {ident.window[0]:.3g}-{ident.window[1]:.4g} s, n = {ident.n}):")
    print(_fmt("omega0", ident.omega0, ident.omega0_std, "rad/s"))
    print(_fmt("lambda", ident.viscous, ident.viscous_std, "1/s"))
    print(_fmt("mu", ident.friction, ident.friction_std, "rad/s^2"))
    if args.fit_offset:
        print(f"  offset   = {math.degrees(ident.offset):.4g} ± {math.degrees(ident.offset_std):.2g} deg")
    print(f"  corr(lambda, mu) = {ident.corr('viscous', 'friction'):+.3f}")
    print(f"  R² = {ident.r2:.6f}, residual rms = {math.degrees(ident.residual_rms):.3g} deg")
    figures = {"fit": fit_figure(ident, rec)}
    val = None
    if args.validate:
        vrec = load_source(args.validate, args, seed_offset=1)
        val = goodness_of_fit(ident, vrec)
        print(f"validation on {args.validate}: R² = {val.r2:.6f} (paper: 0.9967)")
        figures["validation"] = validation_figure(val)
    rest = rfit = None
    barrier = None
    if args.restitution:
        from ...identify import fit_restitution, restitution_from_impacts

        rrec = load_source(args.restitution, args, seed_offset=2)
        rest = restitution_from_impacts(rrec, params=ident)
        print(
            f"restitution from {len(rest.impacts)} impacts: r = {rest.mean:.4f} (spread {rest.std:.3g}), "
            f"weighted {rest.weighted:.4f} ± {rest.weighted_std:.2g}; barrier {math.degrees(rest.barrier_angle):.4g}°"
        )
        rfit = fit_restitution(rrec, ident, length=args.length)
        print(f"restitution, full-response fit: r = {rfit.restitution:.4f} ± {rfit.restitution_std:.2g}")
        figures["restitution"] = restitution_figure(rest)
        barrier = {
            "enabled": True,
            "clearance": float(args.length * math.sin(abs(rest.barrier_angle))),
            "restitution": float(rest.mean),
            "side": -1 if rest.barrier_angle < 0 else 1,
        }
    text = None
    if args.out_case:
        name = args.case_name or Path(args.out_case).stem
        text = case_yaml(ident, name=name, length=args.length, barrier=barrier)
        Path(args.out_case).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out_case).write_text(text)
        print(f"case config written: {args.out_case}")
    if args.figures:
        os.makedirs(args.figures, exist_ok=True)
        for k, fig in figures.items():
            fig.savefig(os.path.join(args.figures, f"{k}.png"), dpi=FIGURE_DPI)
    if not args.no_mlflow:
        from ...tracking.identification import log_identification
        from ...tracking.mlflow_tracker import resolve_tracking_uri

        uri = args.tracking_uri or resolve_tracking_uri(None, Path.cwd() / "runs")
        rid = log_identification(
            ident,
            tracking_uri=uri,
            experiment=args.experiment,
            validation=val,
            restitution=rest,
            restitution_fit=rfit,
            figures=figures,
            case_yaml=text,
            params={"source": label, "validate": args.validate or "", "restitution_source": args.restitution or ""},
        )
        print(f"logged to MLflow run {rid} ({uri})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="tbexp", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("identify", help="identify omega0, lambda, mu from a record")
    p.add_argument("--csv", help="csv record (tbexp.sources.csvfile)")
    p.add_argument("--video", help="240 fps video (tbexp.sources.video.track_video)")
    p.add_argument("--simulate", help="CASE:ANGLE_DEG, e.g. case1:6")
    p.add_argument("--study-test", help="a test of a study as the runner loads it, e.g. case1/6deg/rep01")
    p.add_argument("--override", action="append", help="a Hydra override of that study (repeatable), "
                   "e.g. --override source=video --override source.root=DIR")
    p.add_argument("--validate", help="validation SOURCE (csv, video or CASE:ANGLE)")
    p.add_argument("--restitution", help="Case 2 SOURCE for r (csv, video or CASE:ANGLE)")
    p.add_argument("--out-case", help="write the identified values as a case YAML here")
    p.add_argument("--case-name", help="name in the case YAML (default: the file's stem)")
    p.add_argument("--tracking-uri", help="MLflow tracking URI (default: $MLFLOW_TRACKING_URI or "
                   "sqlite:///<cwd>/runs/mlflow.db, the study's store)")
    p.add_argument("--no-mlflow", action="store_true", help="do not log an MLflow run")
    p.add_argument("--experiment", default="identification", help="MLflow experiment")
    p.add_argument("--figures", help="also save the figures as PNG in this folder")
    p.add_argument("--fit-offset", action="store_true", help="also fit a constant angle offset")
    p.add_argument("--model", default="linear", choices=["linear", "sin"])
    p.add_argument("--length", type=float, default=LENGTH, help=f"pivot to ball centre (m, default {LENGTH})")
    p.add_argument("--noise-deg", type=float, default=0.005, help="rms noise added to simulated θ (deg)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=120.0, help="simulated record length (s)")
    p.add_argument("--rate", type=float, default=FRAME_RATE, help="simulated sampling rate (Hz)")
    p.set_defaults(func=cmd_identify)
    return ap


def main(argv=None) -> int:
    """``tbexp identify``: exit 0 on success, 2 on bad input (one line on stderr)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except TbexpError as exc:
        print(f"tbexp identify: {exc}", file=sys.stderr)
        return 2

