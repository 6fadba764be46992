"""``tbexp.analyze`` on a measured record that carries no model of the apparatus."""

import warnings

import numpy as np
import pytest

import tbexp


def _bare(rec: tbexp.Record) -> tbexp.Record:
    """The same samples with no model, no release angle and no provenance (a measured record)."""
    return tbexp.Record(t=rec.t, theta=rec.theta, omega=rec.omega, alpha=rec.alpha)


def test_analyze_without_model_gives_the_tb_product_and_warns_about_the_energy():
    rec = tbexp.simulate("case1", 10.0, duration=60)
    full = tbexp.analyze(rec)
    with pytest.warns(UserWarning, match="no model of the apparatus"):
        bare = tbexp.analyze(_bare(rec))
    assert "input_energy" not in bare
    for key in ("storage_time", "bandwidth", "tb_product", "tb_product_normalized"):
        assert bare[key] == pytest.approx(full[key], rel=1e-12)


def test_input_energy_uses_the_typed_model_field():
    rec = tbexp.simulate("case1", 10.0, duration=60)
    typed = tbexp.Record(t=rec.t, theta=rec.theta, omega=rec.omega, alpha=rec.alpha, model=rec.model)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = tbexp.analyze(typed)
    assert m["input_energy"] == pytest.approx(rec.model.input_energy(float(rec.theta[0])), rel=1e-12)
    assert np.isfinite(m["input_energy"]) and m["input_energy"] > 0
