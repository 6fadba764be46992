"""Record's typed fields: given, or filled from ``meta``; ``replace`` keeps them in step."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tbexp
from tbexp.record import Record


def _rec(**kw):
    t = np.arange(8) / 240.0
    z = np.zeros(8)
    return Record(t, z, z, z, **kw)


def test_typed_fields_are_filled_from_meta():
    rec = _rec(meta={"theta0": 0.1, "input_energy": 2e-2, "source": "csv", "model": "m"})
    assert (rec.theta0, rec.input_energy, rec.source, rec.model) == (0.1, 2e-2, "csv", "m")


def test_given_typed_fields_win_over_meta():
    rec = _rec(theta0=0.2, source="video", meta={"theta0": 0.1, "source": "csv"})
    assert rec.theta0 == 0.2 and rec.source == "video"


def test_typed_fields_default_to_none():
    rec = _rec()
    assert rec.theta0 is None and rec.input_energy is None and rec.source is None and rec.model is None


def test_replace_with_meta_updates_the_typed_field():
    rec = _rec(meta={"source": "simulated"}).replace(meta={"source": "simulated+noise", "seed": 3})
    assert rec.source == "simulated+noise" and rec.meta["seed"] == 3


def test_simulated_record_carries_the_typed_fields():
    rec = tbexp.simulate("case2", 5.0, duration=5.0)
    assert rec.theta0 == pytest.approx(math.radians(5.0), rel=1e-15)
    assert rec.source == "simulated"
    assert rec.model.barrier.restitution == 0.6
    assert rec.input_energy == pytest.approx(0.5 * 2.8247**2 * math.radians(5.0) ** 2, rel=1e-12)
    assert rec.until(2.0).theta0 == rec.theta0
