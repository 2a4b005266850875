"""What the NLP's multi-start strategies cost and find, and what warm starting buys.

Part 1: on seeded random problems (bat_opt.analysis.random_problems) where the discretised planner finds a
hit, the hit_state NLP solves at that hit time from the three start strategies of
formulations._solve ("best": the discretised optimum only; "branches": the best discretised state
of each arm configuration / root / vertex; "all": every feasible discretised state).

Part 2: the closed-loop situation: the hit time moves by one camera frame (1/150 s). The NLP is
solved at the new time cold (discretised evaluation + multi-start) and warm (from the previous
frame's primal-dual solution, no discretised evaluation).

Run: MPLBACKEND=Agg python benchmarks/nlp_starts_and_warm.py [N_PROBLEMS]
     (BAT_OPT_QUICK=1: 6 problems, one repeat -- a smoke test of the script, tests/test_benchmarks.py)
"""

import os
import sys
import time

import numpy as np

from bat_opt.planners import discretised
from bat_opt.analysis.random_problems import random_problems
from bat_opt import get_planner, solve

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
N = int(sys.argv[1]) if len(sys.argv) > 1 else (6 if QUICK else 80)
REPEATS = 1 if QUICK else 5
FRAME = 1.0 / 150.0


def timed(fn):
    ts, out = [], None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts))


def stats(ms):
    q1, med, q3, p95 = np.percentile(ms, [25, 50, 75, 95])
    return f"median {med:6.2f} ms, p95 {p95:6.2f} ms, IQR {q3 - q1:5.2f} ms"


cases = []
for P in random_problems(N, seed=5, version=1):
    d = discretised.plan(P)
    if d.ok:
        get_planner("nlp").prepare(P)
        cases.append((P, d))
print(f"{len(cases)} of {N} random problems have a discretised plan (seed 5).\n")

print("Part 1: start strategies (each solve's median over", REPEATS, "repeats)")
energy = {}
for strategy in ("best", "branches", "all"):
    ts, E, starts = [], [], []
    for P, d in cases:
        plan, t = timed(lambda: solve(P, "nlp", hit_time=d.t_hit, starts=strategy))
        ts.append(1e3 * t)
        E.append(plan.energy if plan.ok else np.inf)
        starts.append(plan.starts)
    energy[strategy] = np.array(E)
    print(f"  {strategy:<9} {stats(ts)}; starts per solve: median {np.median(starts):.0f}, max {max(starts)}")
for s in ("best", "branches"):
    diff = energy[s] - energy["all"]
    print(f"  '{s}' vs 'all': equal (1e-6 J) on {np.sum(np.abs(diff) <= 1e-6)} of {len(diff)}, "
          f"worse on {np.sum(diff > 1e-6)} (by at most {max(diff.max(), 0):.3g} J)")

print("\nPart 2: the hit time moves by one camera frame (1/150 s)")
cold_t, warm_t, cold_it, warm_it, dE, fails = [], [], [], [], [], 0
for P, d in cases:
    first = solve(P, "nlp", hit_time=d.t_hit)
    t_next = d.t_hit + FRAME
    cold, tc = timed(lambda: solve(P, "nlp", hit_time=t_next))
    warm, tw = timed(lambda: solve(P, "nlp", hit_time=t_next, warm=first.solver_state))
    if not (cold.ok and warm.ok):
        fails += 1
        continue
    cold_t.append(1e3 * tc)
    warm_t.append(1e3 * tw)
    cold_it.append(cold.iterations)
    warm_it.append(warm.iterations)
    dE.append(warm.energy - cold.energy)
dE = np.array(dE)
print(f"  cold: {stats(cold_t)}; Ipopt iterations median {np.median(cold_it):.0f}")
print(f"  warm: {stats(warm_t)}; Ipopt iterations median {np.median(warm_it):.0f}")
print(f"  speed-up of the medians: {np.median(cold_t) / np.median(warm_t):.2f}x; "
      f"warm energy minus cold: median {np.median(dE):+.2e} J, worst {dE.max():+.3g} J, "
      f"equal within 1e-6 J on {np.sum(np.abs(dE) <= 1e-6)} of {len(dE)}")
print(f"  {fails} problem(s) had no plan one frame later (cold or warm).")
