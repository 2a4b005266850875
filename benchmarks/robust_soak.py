"""Soak: robust against min-energy selection on seeded random problems, counting what must not happen.

Run:  python benchmarks/robust_soak.py [N] [SEED]      (default 400 problems, seed 11)
      (BAT_OPT_QUICK=1: 3 problems -- a smoke test of the script, tests/test_benchmarks.py)

Every problem (bat_opt.analysis.random_problems) is planned by every planner with
``selection = "min-energy"`` and ``"robust"`` (the default Uncertainty). Counted per planner:
plans of each; problems where min-energy has a plan and robust has none ("lost"); crashes; plans
with a non-finite energy or spread; ok plans whose re-simulated target error exceeds 1 mm
("unverified"); and problems where the robust plan's robust cost E + w spread^2 exceeds the
min-energy plan's by more than 1e-6 J (robust should never lose on its own cost: the min-energy
hit is feasible for it), with the largest such excess.
"""

import math
import os
import sys
import traceback

from bat_opt.analysis.random_problems import random_problems
from bat_opt.planners import get_planner

PLANNERS = ("discretised", "discretised-min-energy", "nlp", "nlp-free-time")


def main():
    quick = os.environ.get("BAT_OPT_QUICK") == "1"
    n = 3 if quick else int(sys.argv[1]) if len(sys.argv) > 1 else 400
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 11
    stats = {p: dict(min_energy=0, robust=0, lost=0, crashes=0, nan=0, unverified=0, worse=0, most=0.0) for p in PLANNERS}
    for P in random_problems(n, seed=seed, version=1):
        w = P.uncertainty.weight
        for name in PLANNERS:
            s, pl = stats[name], get_planner(name)
            try:
                a, b = pl.solve(P), pl.solve(P.with_settings(selection="robust"))
            except Exception:   # a crash is what this counts
                s["crashes"] += 1
                traceback.print_exc()
                continue
            s["min_energy"] += a.ok
            s["robust"] += b.ok
            s["lost"] += a.ok and not b.ok
            for p in (a, b):
                s["nan"] += p.ok and not (math.isfinite(p.spread) and math.isfinite(p.energy))
                s["unverified"] += p.ok and not p.target_error < 1e-3
            if a.ok and b.ok:
                d = (b.energy + w * b.spread ** 2) - (a.energy + w * a.spread ** 2)
                s["worse"] += d > 1e-6
                s["most"] = max(s["most"], d)
    print(f"{n} random problems (seed {seed}), default Uncertainty\n")
    print("| planner | min-energy plans | robust plans | lost | crashes | NaN | unverified | robust cost higher | by at most [J] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, s in stats.items():
        print(f"| {name} | {s['min_energy']} | {s['robust']} | {s['lost']} | {s['crashes']} | {s['nan']} | "
              f"{s['unverified']} | {s['worse']} | {s['most']:.1e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
