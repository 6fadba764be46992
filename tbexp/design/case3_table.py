"""The Case 3 claim table of docs/reproducing-the-paper.md for any Case 3 config (noise-free).

    .venv/bin/python -m tbexp.design.case3_table [case3_magpylib]

Prints the landscape (equilibrium, frequency, hill, critical energy, impact onset), the
storage time and product at E = 1e-2, and the per-angle table: the normalised product of
the case and of Case 1 at the same angles, impacts, capture, and whether the paper's claim
holds (above Case 1 without impacts, below 0.6 with impacts).
"""

from __future__ import annotations

import math
import sys

__all__ = ["case3_report"]


def case3_report(case: str = "case3_magpylib") -> str:
    from ..model import landscape as L
    from ..model.cases import case_model, load_case
    from ..paper.numbers import case3_claims
    from ..paper.studies import noise_free

    m3, m1 = case_model(case), case_model("case1")
    ls = L.landscape(m3)
    if ls.critical_energy is None:
        raise ValueError(f"{case}: neither a barrier nor a hill in front of it: not a Case 3 config")
    onset = L.impact_onset(m3)
    lines = [f"## {case} (noise-free)", ""]
    mag = m3.magnets[0]
    if hasattr(mag, "dipole_strength"):
        lines.append(f"- equivalent point-dipole strength C = {mag.dipole_strength:.4g} m³/s² per stack")
    hill = "none in front of the block" if ls.hill_top is None else f"{math.degrees(ls.hill_top):.3f}°"
    lines += [
        f"- equilibrium {math.degrees(ls.equilibrium):+.3f}°, small-amplitude frequency "
        f"{ls.small_amplitude_frequency / (2 * math.pi):.4f} Hz, hill top {hill}",
        f"- critical energy {ls.critical_energy:.4g}; impacts from a release at {math.degrees(onset.theta0):.3f}° "
        f"({onset.energy:.4g}); torque at the block {ls.barrier_torque:+.4f} rad/s² (friction μ = {m3.mu})",
    ]
    if ls.critical_energy > 1e-2:
        th = math.degrees(L.release_angle_for_energy(m3, 1e-2))
        _, met = noise_free(m3, th)
        lines.append(f"- at E = 1e-2 ({th:.3f}°): Δt = {met['storage_time']:.2f} s, product "
                     f"{met['tb_product_normalized']:.4f}, impacts {int(met['n_impacts'])}")
    else:
        lines.append("- E = 1e-2 lies above the critical energy: no sub-impact point there")
    lines += ["", "| θ0 (°) | E (above θ_eq) | impacts | Case 3 | Case 1 | holds |", "|---|---|---|---|---|---|"]
    for c in case3_claims(m3, m1, load_case(case)["angles_deg"]):
        if c.captured:
            holds = "no (captured)"
        elif c.impacts == 0:
            holds = "yes" if c.product_case3 > c.product_case1 else "no"
        else:
            holds = "yes (< 0.6)" if c.product_case3 < 0.6 else "no"
        c1 = f"{c.product_case1:.4f}" if c.impacts == 0 else "–"
        lines.append(f"| {c.theta0_deg:g} | {c.energy:.3g} | {c.impacts} | {c.product_case3:.4f} | {c1} | {holds} |")
    return "\n".join(lines)


if __name__ == "__main__":
    for name in sys.argv[1:] or ["case3_magpylib"]:
        print(case3_report(name))
        print()
