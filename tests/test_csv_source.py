"""The csv source: time series exported by other trackers."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.signal import velocity_acceleration
from tbexp.sources import CsvError, read_csv_record, write_csv_record


@pytest.fixture(scope="module")
def sim():
    return tbexp.simulate("case2", 5.1, duration=10.0, rate=240.0)


def test_round_trip(tmp_path, sim):
    path = write_csv_record(sim, tmp_path / "rec.csv")
    rec = read_csv_record(path)
    assert rec.meta["source"] == "csv" and rec.meta["path"] == str(path)
    assert rec.rate == pytest.approx(240.0)
    np.testing.assert_allclose(rec.t, sim.t, atol=1e-9)
    np.testing.assert_allclose(rec.theta, sim.theta, rtol=1e-9, atol=1e-12)
    omega, alpha = velocity_acceleration(sim.t, sim.theta)
    np.testing.assert_allclose(rec.omega, omega, atol=1e-8)
    assert not rec.meta["resampled"]


def test_degrees_and_other_names(tmp_path, sim):
    path = tmp_path / "deg.csv"
    np.savetxt(path, np.column_stack([sim.t * 1e3, np.degrees(sim.theta)]), delimiter=";",
               header="time_ms;angle_deg", comments="")
    rec = read_csv_record(path, time_column="time_ms", time_scale=1e-3)
    np.testing.assert_allclose(rec.theta, sim.theta, atol=1e-9)
    assert rec.meta["angle_unit"] == "deg"


def test_position_with_scale(tmp_path, sim):
    L, s = 1.168, 3900.0
    x_px = L * np.sin(sim.theta) * s
    path = tmp_path / "x.csv"
    np.savetxt(path, np.column_stack([sim.t, x_px]), delimiter=",", header="t,x_px", comments="")
    rec = read_csv_record(path, x_column="x_px", scale=1 / s, length=L)
    np.testing.assert_allclose(rec.theta, sim.theta, atol=1e-6)
    with pytest.raises(CsvError, match="needs scale"):
        read_csv_record(path, x_column="x_px")


def test_jittery_time_is_resampled(tmp_path, sim):
    rng = np.random.default_rng(0)
    t = sim.t + rng.uniform(-0.05, 0.05, sim.t.size) / 240.0
    t[0] = 0.0
    path = tmp_path / "jit.csv"
    np.savetxt(path, np.column_stack([t, sim.theta]), delimiter=",", header="t,theta", comments="")
    rec = read_csv_record(path)
    assert rec.meta["resampled"]
    assert np.allclose(np.diff(rec.t), 1 / 240.0, rtol=1e-3)
    assert np.degrees(np.max(np.abs(rec.theta - np.interp(rec.t, sim.t, sim.theta)))) < 0.05


def test_gap_is_an_error_naming_file_and_line(tmp_path, sim):
    keep = np.ones(sim.t.size, bool)
    keep[500:510] = False
    path = tmp_path / "gap.csv"
    np.savetxt(path, np.column_stack([sim.t[keep], sim.theta[keep]]), delimiter=",", header="t,theta", comments="")
    with pytest.raises(CsvError, match="gap in time before line 502") as exc:
        read_csv_record(path)
    assert exc.value.path == str(path) and str(path) in str(exc.value)


def test_missing_column_and_bad_values(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time,theta\n" + "".join(f"{i / 240},{0.01 * i}\n" for i in range(40)))
    with pytest.raises(CsvError, match="no time column 't'") as exc:
        read_csv_record(path)
    assert "time" in str(exc.value) and str(path) in str(exc.value)
    with pytest.raises(CsvError, match="no angle column 'phi'"):
        read_csv_record(path, time_column="time", angle_column="phi")
    bad = tmp_path / "nan.csv"
    bad.write_text("t,theta\n" + "".join(f"{i / 240},{'oops' if i == 7 else 0.01 * i}\n" for i in range(40)))
    with pytest.raises(CsvError, match="line 9"):
        read_csv_record(bad)
    with pytest.raises(CsvError, match="does not exist"):
        read_csv_record(tmp_path / "none.csv")
    back = tmp_path / "back.csv"
    back.write_text("t,theta\n" + "".join(f"{(i if i != 5 else 3) / 240},0\n" for i in range(40)))
    with pytest.raises(CsvError, match="not increasing"):
        read_csv_record(back)
