"""``tbexp simulate CASE THETA0_DEG``: one simulated release and its T-B metrics, with units."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from ...errors import ConfigError
from .._report import did_you_mean

__all__ = ["main", "build_parser", "UNITS", "known_cases", "format_metrics"]

#: units of the built-in metrics (a plugin's metric without an entry is printed without one)
UNITS = {
    "bandwidth": "rad/s",
    "storage_time": "s",
    "tb_product": "1 (Δt·Δω)",
    "tb_product_normalized": "1 (Δt·Δω / normalisation)",
    "input_energy": "J kg⁻¹ m⁻² (per unit inertia)",
    "envelope_peaks": "count",
    "envelope_end": "s",
    "n_impacts": "count",
    "last_impact_time": "s",
}


def known_cases() -> list[str]:
    """Names of the shipped case configs."""
    from ...model.cases import conf_dir

    return sorted(p.stem for p in (conf_dir() / "case").glob("*.yaml") if not p.stem.startswith("_"))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tbexp simulate",
        description="Simulate one release from rest and print its T-B metrics (each with its unit).",
        epilog="example: tbexp simulate case2 11.2 --duration 300",
    )
    p.add_argument("case", help="a shipped case: " + ", ".join(known_cases()))
    p.add_argument("theta0_deg", type=float, help="release angle θ0 (deg)")
    p.add_argument("--duration", type=float, default=120.0, help="record length (s; default 120)")
    p.add_argument("--rate", type=float, default=240.0, help="sampling rate (Hz; default 240, the camera's)")
    return p


def format_metrics(metrics: dict[str, float]) -> str:
    """One line per metric: name, value, unit."""
    return "\n".join(f"{k:24s} {v:12.6g}  {UNITS.get(k, '')}".rstrip() for k, v in metrics.items())


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    cases = known_cases()
    if a.case not in cases:
        raise ConfigError(f"case {a.case!r}: no such case{did_you_mean(a.case, cases)}; known: {', '.join(cases)}")
    if not math.isfinite(a.theta0_deg):
        raise ConfigError(f"theta0_deg = {a.theta0_deg:g}: must be a finite angle (deg)")
    for name, value, unit in (("--duration", a.duration, "s"), ("--rate", a.rate, "Hz")):
        if not math.isfinite(value) or value <= 0:
            raise ConfigError(f"{name} = {value:g}: must be a positive number ({unit})")
    from ...analyzers.pipeline import analyze
    from ...model.simulate import simulate

    rec = simulate(a.case, a.theta0_deg, duration=a.duration, rate=a.rate)
    print(f"{a.case}, θ0 = {a.theta0_deg:g} deg, {a.duration:g} s at {a.rate:g} Hz")
    print(format_metrics(analyze(rec)))
    return 0
