"""Can the WAM execute the plans? Ruckig / paper / TOPP-RA swings, torques, bat-tip speed.

For the paper's examples and 100 seeded random problems (bat_opt.analysis.random_problems, seed 0), plan
with the discretised planner and the hit_state NLP, under the printed (29) ("paper" swing
model) and under (29) with the jerk ramps ("jerk-limited"), then turn every plan into 500 Hz
joint commands (bat_opt.trajectory.commands.build_commands) and report:

- how many swings fit the time budget t_hit - tau_p,
- how many keep every sampled joint torque inside the WAM's limits (60 / 30 N m, joints 2 / 4),
- how many pass every check (hit state, velocity, acceleration, jerk, torque, ranges),
- the peak bat-tip speed (the WAM's safety module faults at 1.0 m/s by default),
- the time to generate and check one swing plus its follow-through (median over repeats).

Run: MPLBACKEND=Agg python benchmarks/wam_commands.py [N_RANDOM]
     (BAT_OPT_QUICK=1: the default problem and 2 random throws, one timing repeat -- a smoke test
     of the script, tests/test_benchmarks.py)
"""

import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from bat_opt import default_problem, load_problem
from bat_opt.planners import discretised
from bat_opt.trajectory.commands import build_commands
from bat_opt.analysis.random_problems import random_problems
from bat_opt import get_planner, solve

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
N = int(sys.argv[1]) if len(sys.argv) > 1 else (2 if QUICK else 100)
TIMING_REPEATS = 1 if QUICK else 5
EX = Path(__file__).resolve().parents[1] / "examples"
base = [default_problem()] + [load_problem(EX / f"{n}.toml") for n in ("fig7_polygon", "fig8a_pingpong", "fig8b_hexagon")]
if QUICK:
    base = base[:1]
problems = base + random_problems(N, seed=0, version=1)
for P in problems:
    get_planner("nlp").prepare(P)
print(f"{len(problems)} problems: the default (Figs. 5-6), Figs. 7, 8a, 8b and {N} random throws (seed 0).\n"
      if not QUICK else f"{len(problems)} problems (BAT_OPT_QUICK=1): the default and {N} random throws (seed 0).\n")

rows = []
for swing in ("paper", "jerk-limited"):
    for planner in ("discretised", "nlp"):
        plans = []
        for P in problems:
            Q = replace(P, model=replace(P.model, swing=swing))
            plan = discretised.plan(Q) if planner == "discretised" else solve(Q, "nlp")
            if plan.ok:
                plans.append((Q, plan))
        for generator in ("ruckig", "paper", "toppra"):
            fits = torque_ok = all_ok = 0
            tips, times = [], []
            for Q, plan in plans:
                cmd = build_commands(Q, plan, generator)
                if not cmd.made:
                    continue
                fits += 1
                torque_ok += bool(cmd.checks["torque 1"][2] and cmd.checks["torque 2"][2])
                all_ok += cmd.ok
                tips.append(cmd.peak_tip_speed)
                ts = []
                for _ in range(TIMING_REPEATS):
                    t0 = time.perf_counter()
                    build_commands(Q, plan, generator)
                    ts.append(time.perf_counter() - t0)
                times.append(np.median(ts))
            n = len(plans)
            tip = f"{np.median(tips):.2f} / {max(tips):.2f}" if tips else "-"
            t = np.array(times) * 1e3
            tt = f"{np.median(t):.2f} (IQR {np.subtract(*np.percentile(t, [75, 25])):.2f})" if len(t) else "-"
            rows.append((swing, planner, generator, n, fits, torque_ok, all_ok, tip, tt))

print("| swing model | planner | generator | plans | swing fits budget | torques within limits | all checks | bat-tip speed median / max [m/s] | ms per swing + follow-through, median |")
print("|---|---|---|---:|---:|---:|---:|---:|---:|")
for r in rows:
    swing, planner, generator, n, fits, torque_ok, all_ok, tip, tt = r
    pct = lambda k: f"{k} ({100 * k / n:.0f} %)" if n else "-"
    print(f"| {swing} | {planner} | {generator} | {n} | {pct(fits)} | {pct(torque_ok)} | {pct(all_ok)} | {tip} | {tt} |")
print("""
Reading the table:
- 'paper' swings have unbounded jerk (acceleration steps), so their jerk is reported, not checked;
  TOPP-RA's acceleration is piecewise constant for the same reason.
- Under the printed (29) a minimum-energy plan sits on the edge of (31), where the paper's swing
  takes exactly the budget; a jerk-limited swing needs the ramps delta/j more, so some do not fit.
  The jerk-limited swing model adds them to (29) and every Ruckig swing fits.
- Every plan's bat tip moves faster than the WAM safety module's default 1.0 m/s: raise that limit
  before running any of them.""")
