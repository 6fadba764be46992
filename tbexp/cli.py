"""The ``tbexp`` command: the Hydra app, plus utility subcommands.

    tbexp case=case2                         one case over its grid (Hydra overrides)
    tbexp -m case=case1,case2,case3          a multirun; any key can be swept
    tbexp simulate case2 11.2                print a simulation summary
    tbexp analyzers                          list the installed analyzer plugins
    tbexp track VIDEO [...]                  track one video (see docs/video.md)
    tbexp render ...                         render a synthetic video
    tbexp identify ...                       system identification (see docs/identification.md)
"""

from __future__ import annotations

import sys

SUBCOMMANDS = {
    "simulate": "tbexp.cli:_simulate_main",
    "analyzers": "tbexp.cli:_analyzers_main",
    "track": "tbexp.sources.video:main",
    "render": "tbexp.sources.video:main",
    "identify": "tbexp.identify.cli:main",
    "paper": "tbexp.paper:main",
}


def _load(target: str):
    import importlib

    mod, func = target.split(":")
    return getattr(importlib.import_module(mod), func)


def _simulate_main(argv: list[str]) -> int:
    import argparse

    from . import analyze, simulate

    p = argparse.ArgumentParser(prog="tbexp simulate", description="simulate one release and print its T-B metrics")
    p.add_argument("case")
    p.add_argument("theta0_deg", type=float)
    p.add_argument("--duration", type=float, default=120.0)
    p.add_argument("--rate", type=float, default=240.0)
    a = p.parse_args(argv)
    rec = simulate(a.case, a.theta0_deg, duration=a.duration, rate=a.rate)
    for k, v in analyze(rec).items():
        print(f"{k:24s} {v:.6g}")
    return 0


def _analyzers_main(argv: list[str]) -> int:
    from .analyzers import available_analyzers

    for name, an in sorted(available_analyzers().items()):
        print(f"{name:20s} requires={list(an.requires)} version={an.version} ({type(an).__module__})")
    return 0


def hydra_main() -> None:
    import hydra

    from .experiment.job import run_job
    from .experiment.schema import register_schemas
    from .model.cases import conf_dir

    register_schemas()

    @hydra.main(version_base=None, config_path=str(conf_dir()), config_name="config")
    def _app(cfg):
        if not cfg.get("objective"):
            return run_job(cfg)
        from .design.objective import objective_from_job, with_target_angles

        cfg = with_target_angles(cfg)  # a design study: tests at the target energies, too
        return objective_from_job(run_job(cfg), cfg)  # the sweeper wants the objective value(s)

    _app()


def main() -> None:
    argv = sys.argv[1:]
    if argv and argv[0] in SUBCOMMANDS:
        cmd = argv[0]
        fn = _load(SUBCOMMANDS[cmd])
        sys.exit(fn(argv[1:] if cmd not in ("track", "render", "identify") else argv) or 0)
    hydra_main()


if __name__ == "__main__":
    main()
