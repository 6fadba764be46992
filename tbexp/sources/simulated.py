"""The simulated source: repeats that differ the way real repeats do, from one seed.

Per test (case, angle, repeat) a generator seeded by ``(seed, case, angle, repeat)``
draws a release-angle scatter, a restitution scatter and measurement noise on the
angle; the noisy angle then goes through the paper's differentiation chain (10 Hz
3rd-order zero-phase Butterworth, appendix A3), as a tracked video would. The same
seed and config give bit-identical records in any order and any process; with the
noise off every repeat equals the noise-free simulation.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model.cases import case_model
from ..model.pendulum import PendulumModel
from ..model.simulate import simulate
from ..record import Record
from ..signal.differentiate import velocity_acceleration
from .base import TestSpec
from .params import SimulatedParams
from .registry import build_params

__all__ = ["SimulatedSource", "SimulatedParams", "repeat_rng", "shipped_defaults"]


def repeat_rng(seed: int, case: str, theta0_deg: float, repeat: int) -> np.random.Generator:
    """The generator of one repeat: independent of test order, process and angle grid."""
    key = [int(seed) & 0xFFFFFFFF, zlib.crc32(case.encode()), int(round(theta0_deg * 1e6)) & 0xFFFFFFFF, int(repeat)]
    return np.random.default_rng(np.random.SeedSequence(key))


def shipped_defaults() -> dict[str, Any]:
    """The simulated source's defaults (a fresh dict): :class:`~tbexp.sources.params.SimulatedParams`."""
    return {"name": "simulated", **dataclasses.asdict(SimulatedParams())}


class SimulatedSource:
    """Tests simulated with :func:`tbexp.simulate` plus realistic scatter and noise."""

    name = "simulated"
    params = SimulatedParams

    def __init__(self, *, source_cfg: Mapping[str, Any], case_cfg: Mapping[str, Any], repeats: int, seed: int):
        p = build_params(SimulatedParams, source_cfg)  # unknown keys, types and choices: errors naming source.<key>
        self.settings = p
        self.cfg = {"name": self.name, **dataclasses.asdict(p)}  # resolved: the cache key's source part
        self.case_cfg = dict(case_cfg)
        self.repeats = int(repeats)
        self.seed = int(seed)
        self.model = case_model(self.case_cfg)  # validates the physical parameters now
        self.noise_on = bool(p.noise.enabled)
        self.sigma_release = p.noise.release_angle_deg if self.noise_on else 0.0
        self.sigma_r = p.noise.restitution if self.noise_on else 0.0
        self.sigma_angle = p.noise.angle_deg if self.noise_on else 0.0
        self.differentiate = p.differentiate == "always" or (p.differentiate == "auto" and self.sigma_angle > 0)
        self.duration = p.duration
        self.settle = p.settle
        self.rate = p.rate
        self.solver = p.solver
        self.render = p.render
        if self.repeats < 1:
            raise ValueError(f"repeats: must be at least 1, got {self.repeats}")
        for ang in self.case_cfg["angles_deg"]:
            self.model.check_release(math.radians(float(ang)))

    def tests(self) -> list[TestSpec]:
        case = str(self.case_cfg["name"])
        return [
            TestSpec(case=case, theta0_deg=float(a), repeat=k)
            for a in self.case_cfg["angles_deg"]
            for k in range(self.repeats)
        ]

    def fingerprint(self, spec: TestSpec) -> Mapping[str, Any]:
        return {
            "source": dict(self.cfg.items()),
            "case": self.case_cfg,
            "seed": self.seed,
            "test": [spec.case, spec.theta0_deg, spec.repeat],
        }

    def draw(self, spec: TestSpec) -> dict[str, Any]:
        """The repeat's scatter: actual release angle and restitution, and the noise generator."""
        rng = repeat_rng(self.seed, spec.case, spec.theta0_deg, spec.repeat)
        theta0 = spec.theta0_deg + (self.sigma_release * rng.standard_normal() if self.sigma_release else 0.0)
        overrides: dict[str, Any] = {}
        if self.model.barrier is not None and self.sigma_r:
            r = self.model.barrier.restitution + self.sigma_r * rng.standard_normal()
            overrides["restitution"] = min(1.0, max(0.0, r))
        return {"theta0_deg": theta0, "overrides": overrides, "rng": rng}

    def load(self, spec: TestSpec) -> Record:
        d = self.draw(spec)
        rec = simulate(
            self.model, d["theta0_deg"], duration=self.duration, rate=self.rate, solver=self.solver,
            settle=self.settle, **d["overrides"]
        )
        model = rec.model  # the case's model with this test's drawn overrides
        assert isinstance(model, PendulumModel)
        barrier = model.barrier
        meta = {
            "case": spec.case,
            "theta0_nominal_deg": spec.theta0_deg,
            "repeat": spec.repeat,
            "restitution_actual": None if barrier is None else barrier.restitution,
            "noise_angle_deg": self.sigma_angle,
            "differentiated": self.differentiate and not self.render,
        }
        if self.render:
            return self._render_and_track(rec, spec, meta)
        theta, omega, alpha = rec.theta, rec.omega, rec.alpha
        if self.sigma_angle > 0:  # camera tracking noise on the angle
            theta = theta + math.radians(self.sigma_angle) * d["rng"].standard_normal(theta.shape)
        if self.differentiate:  # then the paper's chain, as for a video (appendix A3)
            omega, alpha = velocity_acceleration(
                rec.t, theta, cutoff=self.settings.cutoff, order=self.settings.order
            )
        return rec.replace(theta=theta, omega=omega, alpha=alpha, meta=meta)

    def _render_and_track(self, rec: Record, spec: TestSpec, meta: dict) -> Record:
        """The virtual experiment: render the repeat to a video, then track it like a real one."""
        import os
        import tempfile

        from .render import render_video
        from .video import track_video

        render_opts = dict(self.settings.options.render)
        with tempfile.TemporaryDirectory(prefix="tbexp-render-") as tmp:
            path = os.path.join(tmp, f"{spec.case}_{spec.theta0_deg:g}_{spec.repeat}.mp4")
            render_video(rec, path, **render_opts)
            tracked = track_video(path, length=self.model.length, **dict(self.settings.options.track))
        return tracked.replace(
            events=rec.events,
            meta={**meta, "source": "simulated+video", "model": self.model, "theta0": rec.theta0,
                  "input_energy": rec.input_energy},
        )
