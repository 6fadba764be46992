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


def test_a_measured_record_that_ends_long_before_its_envelope_warns_about_the_extrapolation():
    rec = tbexp.simulate("case1", 10.0, duration=20)
    with pytest.warns(UserWarning, match=r"envelope reaches zero only at .* by extrapolation"):
        tbexp.analyze(_bare(rec))


def test_a_measured_record_that_lasts_until_rest_does_not_warn_about_extrapolation():
    rec = tbexp.simulate("case2", 11.2, duration=120)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tbexp.analyze(_bare(rec))
    assert not [w for w in caught if "extrapolation" in str(w.message)]


def test_a_short_simulated_record_does_not_warn_about_extrapolation():
    rec = tbexp.simulate("case1", 10.0, duration=20)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tbexp.analyze(rec)
    assert not [w for w in caught if "extrapolation" in str(w.message)]
