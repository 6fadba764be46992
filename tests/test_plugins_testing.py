"""tbexp.testing, the plugin author's kit: a closed-form record, one analyzer run without
installing it (object, class or plain function), the declared-metrics check."""

import numpy as np
import pytest

from tbexp import testing
from tbexp.analyzers import AnalyzerResult, Metric, NoParams, analyzer


class PeakClass:
    """A class-based analyzer (no decorator)."""

    name = "peak_class"
    requires = ()
    params = NoParams
    version = "2"
    metrics = (Metric("peak", "rad/s", "largest |θ'|"),)

    def __call__(self, record, upstream, params):
        return AnalyzerResult(metrics={"peak": float(np.abs(record.omega).max())})


def first_peak_time(record, upstream, params):
    """A plain function: when the envelope's first maximum is."""
    return AnalyzerResult(metrics={"t_first": float(upstream["envelope"].arrays["envelope"].peak_times[0])})


def test_make_record_is_the_closed_form_with_exact_derivatives():
    rec = testing.make_record(amplitude=0.3, omega0=2.5, decay=0.1, duration=20.0, rate=1000.0)
    assert rec.theta[0] == pytest.approx(0.3)
    assert np.allclose(np.gradient(rec.theta, rec.t)[1:-1], rec.omega[1:-1], atol=2e-5)
    assert np.allclose(np.gradient(rec.omega, rec.t)[1:-1], rec.alpha[1:-1], atol=5e-5)
    assert rec.meta["source"] == "synthetic" and rec.meta["theta0"] == 0.3


def test_run_analyzer_takes_a_class_and_checks_its_metrics():
    rec = testing.make_record(amplitude=1.0, omega0=2.0, decay=0.0, duration=10.0)
    res = testing.run_analyzer(PeakClass, rec)
    assert res.metrics["peak"] == pytest.approx(2.0, rel=1e-4)
    testing.check_metrics(PeakClass, res)


def test_run_analyzer_takes_a_plain_function_and_computes_its_upstream():
    # the maxima of |θ'| of e^(-σt) cos(ω0 t) satisfy tan(ω0 t + φ) = ω0/σ, tan φ = σ/ω0
    sigma, w0 = 0.05, 3.0
    rec = testing.make_record(amplitude=0.2, omega0=w0, decay=sigma, duration=30.0)
    fn = testing.as_analyzer(first_peak_time)
    assert fn.name == "first_peak_time"
    res = testing.run_analyzer(analyzer(name="first_peak_time", requires=("envelope",))(first_peak_time), rec)
    phi = np.arctan(sigma / w0)
    assert res.metrics["t_first"] == pytest.approx((np.arctan(w0 / sigma) - phi) / w0, abs=1e-3)


def test_run_analyzer_runs_on_a_read_only_record():
    @analyzer(name="scribbler")
    def scribbler(record, upstream, params):
        record.theta[0] = 1.0
        return AnalyzerResult()

    with pytest.raises(ValueError, match="read-only"):
        testing.run_analyzer(scribbler, testing.make_record())


def test_check_metrics_lists_what_is_missing_undeclared_or_without_unit():
    @analyzer(name="sloppy", metrics=[Metric("a"), ("b", "s")])
    def sloppy(record, upstream, params):
        return AnalyzerResult(metrics={"a": 1.0, "c": 2.0})

    res = sloppy(testing.make_record(), {}, NoParams())  # run_analyzer would refuse 'c' already
    with pytest.raises(AssertionError) as err:
        testing.check_metrics(sloppy, res)
    msg = str(err.value)
    assert "'a' has no unit" in msg and "'b' is missing" in msg and "'c' is not declared" in msg
