"""System identification: ω0, λ, μ from θ(t); validation R²; restitution r.

Simulated "measurements": the paper's parameters (λ = 0.0056 1/s, ω0 = 2.8247 rad/s,
μ = 0.0056 rad/s², appendix A4), 0.005° rms Gaussian noise on θ with a fixed seed, θ' and
θ'' recomputed by the measurement chain (appendix A3) as a real measurement would be.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

import tbexp
from tbexp.identify import (
    case_yaml,
    fit_restitution,
    goodness_of_fit,
    identify,
    initial_guess,
    restitution_from_impacts,
)
from tbexp.model import PendulumModel
from tbexp.signal import velocity_acceleration

OMEGA0, LAM, MU = 2.8247, 0.0056, 0.0056
NOISE_DEG = 0.005


def measured(rec, seed, noise_deg=NOISE_DEG, offset=0.0):
    rng = np.random.default_rng(seed)
    th = rec.theta + offset + rng.normal(0.0, math.radians(noise_deg), rec.theta.shape)
    om, al = velocity_acceleration(rec.t, th)
    return rec.replace(theta=th, omega=om, alpha=al, events=(), energies=None, meta={"source": "test"})


@pytest.fixture(scope="module")
def rec6():
    return measured(tbexp.simulate("case1", 6.0), seed=6)


@pytest.fixture(scope="module")
def rec15():
    return measured(tbexp.simulate("case1", 15.0), seed=15)


@pytest.fixture(scope="module")
def ident6(rec6):
    return identify(rec6)


@pytest.fixture(scope="module")
def rec_case2():
    return measured(tbexp.simulate("case2", 8.6, duration=60.0), seed=86)


# --- identification on 6° -------------------------------------------------------------


def test_omega0_within_0p05_percent(ident6):
    assert abs(ident6.omega0 / OMEGA0 - 1) < 5e-4


def test_viscous_within_5_percent(ident6):
    assert abs(ident6.viscous / LAM - 1) < 0.05


def test_friction_within_5_percent(ident6):
    assert abs(ident6.friction / MU - 1) < 0.05


def test_errors_consistent_with_reported_uncertainties(ident6):
    # honest uncertainties: each error within 4 standard uncertainties
    for name, true in (("omega0", OMEGA0), ("viscous", LAM), ("friction", MU)):
        assert abs(getattr(ident6, name) - true) < 4 * ident6.std(name), name


def test_viscous_friction_trade_off_is_a_strong_negative_correlation(ident6):
    c = ident6.corr("viscous", "friction")
    assert -1.0 < c < -0.5
    assert np.allclose(ident6.correlation, ident6.correlation.T)


def test_fit_quality_is_at_the_noise_level(ident6):
    assert ident6.residual_rms == pytest.approx(math.radians(NOISE_DEG), rel=0.05)
    assert ident6.r2 > 0.9999


def test_fit_window_ends_before_the_friction_stick(ident6):
    stick = tbexp.simulate("case1", 6.0).events[-1]
    assert stick.kind == "stick"
    assert ident6.window[1] < stick.time


# --- identification on 15° ------------------------------------------------------------


def test_identify_on_15_degrees_within_tolerances(rec15):
    idn = identify(rec15)
    assert abs(idn.omega0 / OMEGA0 - 1) < 5e-4
    assert abs(idn.viscous / LAM - 1) < 0.05
    assert abs(idn.friction / MU - 1) < 0.05


# --- initial guesses ------------------------------------------------------------------


def test_initial_frequency_from_spectrum_peak(rec6):
    g = initial_guess(rec6)
    assert abs(g.omega0 / OMEGA0 - 1) < 1e-3


def test_initial_decay_shape_linear_for_friction_dominated_record(rec6):
    assert initial_guess(rec6).decay_shape == "linear"


def test_initial_decay_shape_exponential_for_viscous_record():
    rec = measured(tbexp.simulate("case1", 6.0, duration=60.0, viscous=0.05, friction=0.0), seed=1)
    g = initial_guess(rec)
    assert g.decay_shape == "exponential"
    assert g.viscous == pytest.approx(0.05, rel=0.05)


def test_offset_is_identified_when_requested():
    off = math.radians(0.3)
    rec = measured(tbexp.simulate("case1", 6.0, duration=60.0), seed=3, offset=off)
    idn = identify(rec, fit_offset=True)
    assert abs(idn.offset - off) < math.radians(0.002)
    assert abs(idn.omega0 / OMEGA0 - 1) < 5e-4


# --- validation -----------------------------------------------------------------------


def test_validation_r2_on_15_degrees(ident6, rec15):
    assert goodness_of_fit(ident6, rec15).r2 >= 0.99


def test_validation_figure_is_a_figure_with_time_and_spectrum_panels(ident6, rec15, tmp_path):
    from matplotlib.figure import Figure

    from tbexp.identify.figures import validation_figure

    fig = validation_figure(goodness_of_fit(ident6, rec15), wavelet=False)
    assert isinstance(fig, Figure)
    assert len(fig.axes) >= 2
    fig.savefig(tmp_path / "v.png")
    assert (tmp_path / "v.png").stat().st_size > 1000


# --- errors ---------------------------------------------------------------------------


def test_no_oscillation_is_a_clear_error():
    t = np.arange(0, 60, 1 / 240)
    rng = np.random.default_rng(0)
    th = 1e-3 + rng.normal(0, math.radians(NOISE_DEG), t.shape)
    rec = tbexp.Record(t=t, theta=th, omega=0 * t, alpha=0 * t)
    with pytest.raises(ValueError, match="no oscillation"):
        identify(rec)


def test_record_shorter_than_one_period_is_a_clear_error():
    rec = measured(tbexp.simulate("case1", 6.0, duration=1.8), seed=2)
    with pytest.raises(ValueError, match="too short for one period"):
        identify(rec)


# --- restitution ----------------------------------------------------------------------


def test_restitution_from_impacts_within_0p03(rec_case2):
    rs = restitution_from_impacts(rec_case2)
    assert abs(rs.mean - 0.6) < 0.03


def test_restitution_per_impact_found_for_every_impact(rec_case2):
    rs = restitution_from_impacts(rec_case2)
    true = tbexp.simulate("case2", 8.6, duration=60.0).impacts
    assert len(rs.impacts) == len(true)
    assert np.allclose([i.time for i in rs.impacts], [e.time for e in true], atol=0.01)


def test_barrier_angle_estimated_from_impact_positions(rec_case2):
    rs = restitution_from_impacts(rec_case2)
    assert abs(math.degrees(rs.barrier_angle) - math.degrees(-math.asin(0.03 / 1.168))) < 0.02


def test_restitution_full_response_fit_cross_check(rec_case2, ident6):
    fr = fit_restitution(rec_case2, ident6)
    assert abs(fr.restitution - 0.6) < 0.03


# --- case config ----------------------------------------------------------------------


def test_case_yaml_round_trip_loads_as_model(ident6):
    text = case_yaml(ident6, name="mycase")
    cfg = yaml.safe_load(text)
    model = PendulumModel.from_config(cfg)
    assert model.omega0 == ident6.omega0
    assert model.damping == ident6.viscous
    assert model.mu == ident6.friction
    assert model.barrier is None
    assert cfg == {**tbexp.model.cases.load_case("case1"), **{k: cfg[k] for k in ("name", "description", "omega0", "viscous", "friction")}}


def _run(code: str) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
    return out.stdout.strip()


def test_tbexp_identify_identifies_after_its_lazy_lookup_imported_the_subpackage():
    # the first lookup imports the subpackage, which rebinds tbexp.identify to it
    code = ("import tbexp; rec = tbexp.simulate('case1', 10.0, duration=40.0); tbexp.identify;"
            "print(round(tbexp.identify(rec).omega0, 4), tbexp.identify.case_yaml is not None)")
    assert _run(code) == "2.8247 True"


def test_tbexp_identify_identifies_after_its_subpackage_was_imported_first():
    code = ("import tbexp.identify, tbexp; rec = tbexp.simulate('case1', 10.0, duration=40.0);"
            "print(round(tbexp.identify(rec).omega0, 4))")
    assert _run(code) == "2.8247"
