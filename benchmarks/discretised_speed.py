"""Benchmark: how long the discretised planner takes per hit time and per scan.

Run:  MPLBACKEND=Agg python benchmarks/discretised_speed.py
      (BAT_OPT_QUICK=1: two runs per case -- a smoke test of the script, tests/test_benchmarks.py)

For the default problem and each example file this times, with the problem's own settings
(400 contact samples on smooth shapes, 11 normals per polygon vertex):
  * one plan at a fixed hit time (the file's task.hit_time, or the paper's printed impact time),
  * a full scan as Algorithm 1 does it (hit_time None, policy "earliest": the first hit time
    with a feasible state, evaluated 16 hit times at a time),
  * a full scan with policy "min-energy" (every hit time in reach, in one batch).
Each is run once to warm up and then RUNS times; the table gives the median, the 95th
percentile and the interquartile range of the wall time (time.perf_counter around
bat_opt.planners.discretised.plan, which includes re-simulating and checking the plan), with the
compiled kernels (bat_opt.kernels, the default) and with numpy (BAT_OPT_KERNELS=0), one after the
other. It prints a markdown table for docs/measurements/ (2026-12-15-speed.md has the last).
"""

import os
import platform
import time
from pathlib import Path

import numpy as np

import bat_opt
from bat_opt.planners import discretised

HERE = Path(__file__).resolve().parents[1] / "examples"
RUNS = 2 if os.environ.get("BAT_OPT_QUICK") == "1" else 60
#: the paper's hit time for each example (Figs. 6, 7, 8a, 8b)
PAPER_HIT_TIME = {"default": 0.39, "fig5_6_ellipse": 0.39, "fig7_polygon": 0.45, "fig8a_pingpong": 0.45,
                  "fig8b_hexagon": 0.3}


def bench(fn, runs=RUNS):
    out = fn()  # warm-up
    t = np.empty(runs)
    for i in range(runs):
        t0 = time.perf_counter()
        fn()
        t[i] = time.perf_counter() - t0
    q1, med, q3, p95 = np.percentile(t, [25, 50, 75, 95]) * 1000
    return out, med, p95, q3 - q1


def main():
    problems = [("default", bat_opt.default_problem())]
    problems += [(p.stem, bat_opt.load_problem(p)) for p in sorted(HERE.glob("fig*.toml"))]
    print(f"Wall time of bat_opt.planners.discretised.plan, {RUNS} runs after one warm-up run, on {platform.machine()} "
          f"({os.cpu_count()} CPUs), Python {platform.python_version()}, numpy {np.__version__}.\n")
    header = ("| problem | what | result | hit times evaluated | kernels: median [ms] | p95 [ms] | IQR [ms] "
              "| numpy: median [ms] | p95 [ms] | IQR [ms] |")
    print(header)
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    per_time = []
    for name, P in problems:
        t_fix = P.task.hit_time if P.task.hit_time is not None else PAPER_HIT_TIME[name]
        scan = P.with_task(hit_time=None)
        cases = [(f"fixed hit time {t_fix:g} s", lambda: discretised.plan(P, hit_time=t_fix)),
                 ("scan, earliest", lambda: discretised.plan(scan, policy="earliest")),
                 ("scan, min-energy", lambda: discretised.plan(scan, policy="min-energy"))]
        for what, fn in cases:
            cols = []
            for on in ("1", "0"):     # the compiled kernels (the default), then numpy (bat_opt.kernels)
                os.environ["BAT_OPT_KERNELS"] = on
                plan, med, p95, iqr = bench(fn)
                cols.append(f"{med:.2f} | {p95:.2f} | {iqr:.2f}")
                if what.startswith("scan, min") and on == "1":
                    per_time.append(med / max(plan.hit_times_scanned, 1))
            os.environ.pop("BAT_OPT_KERNELS")
            result = f"t = {plan.t_hit:.3f}, E = {plan.energy:.2f} J" if plan.ok else f"no plan ({plan.status.value})"
            n = max(plan.hit_times_scanned, 1)
            print(f"| {name} | {what} | {result} | {n} | {cols[0]} | {cols[1]} |")
    print("\nThe default problem and fig5_6_ellipse.toml are the same problem (two rows as a check of the noise).")
    print(f"With the kernels a 'min-energy' scan, which evaluates every hit time in reach in one batch, costs\n"
          f"{np.min(per_time):.2f}-{np.max(per_time):.2f} ms per hit time. "
          f"The 'earliest'\nscan stops at the first chunk of 16 hit times that holds a feasible state, so its cost "
          f"depends on\nhow early the object becomes hittable.")


if __name__ == "__main__":
    main()
