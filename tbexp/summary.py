"""A quick simulation summary of the three cases (``python -m tbexp.summary``)."""

from __future__ import annotations

import math
import time

from .model.cases import CASE_NAMES, load_case
from .model.simulate import simulate


def main() -> None:
    print(f"{'case':6} {'theta0':>7} {'E_in':>10} {'impacts':>7} {'rest at (s)':>11} {'ms':>7}")
    for name in CASE_NAMES:
        for ang in load_case(name)["angles_deg"]:
            t0 = time.perf_counter()
            rec = simulate(name, ang)
            ms = 1e3 * (time.perf_counter() - t0)
            stick = [e.time for e in rec.events if e.kind == "stick"]
            rest = f"{stick[0]:.2f}" if stick else "-"
            print(f"{name:6} {ang:7.2f} {rec.meta['input_energy']:10.3e} {len(rec.impacts):7d} {rest:>11} {ms:7.1f}")


if __name__ == "__main__":
    main()
