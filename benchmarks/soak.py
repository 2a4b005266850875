"""Soak test: many seeded random problems through every planner, counting what must never happen.

For each problem of bat_opt.analysis.random_problems and each registered planner it counts:

- crashes (any exception out of a planner),
- NaN or infinity in the plan's JSON (``json.dumps(..., allow_nan=False)``),
- printed plans that fail an independent re-check (bat_opt.verify.check_plan on a fresh
  re-simulation, every check within its tolerance, the target within 1 mm),
- broken guarantees: ``nlp`` without a plan where the discretised planner has one, or higher in
  energy than it at the same hit time; ``nlp-free-time`` without a plan where the discretised
  planner has one, or higher in energy than its earliest-time plan (tie: 1e-6 J).

Run: ``python benchmarks/soak.py [--problems 10000] [--seed 0] [--jobs 2]``; it prints one line per
planner and a verdict, and exits 1 if anything above happened.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from bat_opt import solve
from bat_opt.analysis.compare import ENERGY_TIE
from bat_opt.analysis.random_problems import random_problems
from bat_opt.model.constants import TARGET_TOL
from bat_opt.parallel import run_tasks
from bat_opt.planners import planner_names
from bat_opt.verify import _tolerance, check_plan


def _one(args):
    """Every planner on problem ``k``: a row of counts per planner."""
    seed, k, P = args
    out = {}
    for name in planner_names():
        kw = {"hit_time": out["discretised"]["t_hit"]} if name == "nlp" and out.get("discretised", {}).get("ok") else {}
        t0 = time.perf_counter()
        try:
            plan = solve(P, name, **kw)
        except Exception as e:  # noqa: BLE001 -- counting crashes is the point
            out[name] = {"crash": f"{type(e).__name__}: {e}"}
            continue
        row = {"ok": plan.ok, "energy": plan.energy, "t_hit": plan.t_hit, "time": time.perf_counter() - t0,
               "refinement": plan.refinement}
        try:
            json.dumps(plan.to_dict(), allow_nan=False)
        except ValueError:
            row["nan"] = True
        if plan.ok:
            checks = check_plan(P, plan)
            bad = {c: v for c, v in checks.items() if not v <= _tolerance(c)}
            if bad or not plan.target_error <= TARGET_TOL:
                row["unverified"] = bad or {"target error": plan.target_error}
        out[name] = row
    return k, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (a local Dask cluster; 1: in-process)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    problems = random_problems(args.problems, args.seed, version=1)
    tasks = [(args.seed, k, P) for k, P in enumerate(problems)]
    results = dict(run_tasks(_one, tasks, workers=args.jobs, desc="soak"))
    names = planner_names()
    bad = 0
    print(f"{args.problems} random problems (seed {args.seed}), {len(names)} planners, "
          f"{time.perf_counter() - t0:.0f} s on {args.jobs} process(es)")
    for name in names:
        rows = [results[k][name] for k in sorted(results)]
        crashes = [r["crash"] for r in rows if "crash" in r]
        nans = sum(bool(r.get("nan")) for r in rows)
        unverified = sum("unverified" in r for r in rows)
        found = sum(bool(r.get("ok")) for r in rows)
        kept = sum(r.get("refinement") == "start kept" for r in rows)
        times = sorted(r["time"] for r in rows if "time" in r)
        med = times[len(times) // 2] * 1e3 if times else math.nan
        line = (f"  {name:<24} plans {found:>5}  crashes {len(crashes)}  NaN {nans}  unverified {unverified}"
                f"  median {med:.1f} ms" + (f"  start kept {kept}" if kept else ""))
        print(line)
        for c in crashes[:3]:
            print(f"      crash: {c}")
        bad += len(crashes) + nans + unverified
    broken = []
    for k in sorted(results):
        r = results[k]
        for name, ref in (("nlp", "discretised"), ("nlp-free-time", "discretised")):
            n, ref_row = r.get(name, {}), r.get(ref, {})
            if ref_row.get("ok") and (not n.get("ok") or n["energy"] > ref_row["energy"] + ENERGY_TIE):
                broken.append(f"random-{args.seed}-{k}: {name} " + ("no plan" if not n.get("ok") else
                                                                      f"{n['energy'] - ref_row['energy']:+.3g} J"))
    print(f"  guarantees broken: {len(broken)}" + "".join(f"\n      {b}" for b in broken[:20]))
    bad += len(broken)
    print("verdict: " + ("clean" if bad == 0 else f"{bad} failures"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
