"""Energy balance: initial energy = kinetic + potential + viscous + friction + impact, at every sample."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tbexp

W0 = 2.8247


def _balance(rec):
    e = rec.energies
    total = e.kinetic + e.potential + e.viscous + e.friction + e.impact
    return float(np.max(np.abs(total - total[0])) / total[0])


@pytest.mark.parametrize("case, th_deg", [("case1", 6.0), ("case1", 15.0), ("case2", 1.6), ("case2", 11.2)])
def test_exact_energy_balance_to_1e_9(case, th_deg):
    rec = tbexp.simulate(case, th_deg, solver="exact")
    assert rec.energies.total[0] == pytest.approx(0.5 * W0**2 * math.radians(th_deg) ** 2, rel=1e-15)
    assert _balance(rec) <= 1e-9


@pytest.mark.parametrize("th_deg", [3.3, 6.9, 9.6])
def test_case3_fast_energy_balance_to_1e_7(th_deg):
    rec = tbexp.simulate("case3", th_deg)
    assert rec.meta["solver"] == "fast"
    assert _balance(rec) <= 1e-7


def test_case2_general_energy_balance_to_1e_7():
    assert _balance(tbexp.simulate("case2", 11.2, solver="general")) <= 1e-7


def test_dissipated_parts_are_non_negative_and_non_decreasing():
    rec = tbexp.simulate("case2", 11.2, solver="exact")
    for part in ("viscous", "friction", "impact"):
        x = getattr(rec.energies, part)
        assert x[0] == 0.0
        assert np.all(np.diff(x) >= -1e-15), part


def test_impact_loss_equals_the_kinetic_energy_jumps():
    """Impact energy = Σ ½(ω⁻² − ω⁺²) = Σ ½(1 − r²) ω⁻² over the events."""
    rec = tbexp.simulate("case2", 11.2, solver="exact")
    expect = sum(0.5 * (1 - 0.36) * e.omega_before**2 for e in rec.impacts)
    assert rec.energies.impact[-1] == pytest.approx(expect, rel=1e-13)


def test_case3_initial_energy_is_the_input_energy_above_the_shifted_equilibrium():
    rec = tbexp.simulate("case3", 6.9)
    m = rec.meta["model"]
    v_eq = float(m.potential(m.equilibrium()))
    assert rec.energies.total[0] - v_eq == pytest.approx(rec.meta["input_energy"], rel=1e-12)
