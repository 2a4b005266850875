"""Benchmark: planning time, spread and energy of robust against min-energy selection.

Run:  python benchmarks/robust_selection.py [N]
      (BAT_OPT_QUICK=1: 3 problems -- a smoke test of the script, tests/test_benchmarks.py)

Draws seeded random problems (bat_opt.analysis.random_problems, seed 0) until N (default 50) have
a discretised plan, and plans each with ``[planner] selection = "min-energy"`` and ``"robust"``
(docs/model.md, sec. 13; the default Uncertainty) in these cases:

  * discretised, fixed hit time (the earliest plan's): what the closed loop does every frame;
  * nlp, fixed hit time (cold multi-start), and nlp warm-started from the plan at the same time;
  * discretised scan, "earliest" (Algorithm 1) and "min-energy" policy (every hit time);
  * nlp-free-time.

Each case runs once per problem after one warm-up run per shape (so CasADi's solver and
miss-Jacobian builds are not timed; their one-off cost is printed separately). The table gives
per case and selection the wall time per plan (median, p95; time.perf_counter around the
planner's solve, re-simulation and checks included), the plans found, the median predicted spread
[mm], and for robust how often its plan differs from min-energy's and, where it does, the median
ratio of the spreads (robust / min-energy) and the median energy robust paid for it.
"""

import os
import platform
import sys
import time

import numpy as np

from bat_opt.analysis.random_problems import random_problems
from bat_opt.planners import get_planner

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
SELECTIONS = ("min-energy", "robust")


def cases(P, t_fix):
    """(name, callable(problem with a selection) -> Plan) of every case."""
    d, dme, nlp, nft = (get_planner(n) for n in ("discretised", "discretised-min-energy", "nlp", "nlp-free-time"))

    def warm(Q):
        first = nlp.solve(Q, nlp.Options(hit_time=t_fix))
        return (lambda: nlp.solve(Q, nlp.Options(hit_time=t_fix), warm=first.solver_state)) if first.ok else None

    return [
        ("discretised, fixed hit time", lambda Q: lambda: d.solve(Q, d.Options(hit_time=t_fix))),
        ("nlp, fixed hit time (cold)", lambda Q: lambda: nlp.solve(Q, nlp.Options(hit_time=t_fix))),
        ("nlp, fixed hit time (warm)", warm),
        ("discretised scan, earliest", lambda Q: lambda: d.solve(Q)),
        ("discretised scan, min-energy", lambda Q: lambda: dme.solve(Q)),
        ("nlp-free-time", lambda Q: lambda: nft.solve(Q)),
    ]


def differ(a, b) -> bool:
    """Whether two plans are different hit states (beyond a solver's tolerance: 1e-6 s, rad, rad/s)."""
    x = np.array([a.t_hit, *a.theta, *a.theta_dot])
    y = np.array([b.t_hit, *b.theta, *b.theta_dot])
    return bool(np.max(np.abs(x - y)) > 1e-6)


def build_times(P):
    """One-off cost of building the NLP solvers (cold and warm) for each selection [s]."""
    from formulations import _nlp
    from formulations._solve import structure

    out = {}
    for sel in SELECTIONS:
        Q = P.with_settings(selection=sel)
        _nlp.build.cache_clear()
        t0 = time.perf_counter()
        for free in (False, True):
            _nlp.build(structure(Q, free))
        out[sel] = time.perf_counter() - t0
    return out


def main():
    n = 3 if QUICK else int(sys.argv[1]) if len(sys.argv) > 1 else 50
    d = get_planner("discretised")
    problems = []
    for P in random_problems(8 * n + 50, seed=0, version=1):
        plan = d.solve(P)
        if plan.ok:
            problems.append((P, plan.t_hit))
        if len(problems) == n:
            break
    print(f"{len(problems)} random problems with a discretised plan (bat_opt.analysis.random_problems, seed 0), "
          f"default Uncertainty, on {platform.machine()} ({os.cpu_count()} CPUs), Python {platform.python_version()}.\n")
    b = build_times(problems[0][0])
    print(f"NLP solver build (fixed + free time, cold), {type(problems[0][0].object.shape).__name__}: "
          f"min-energy {b['min-energy']:.2f} s, robust {b['robust']:.2f} s\n")
    warmed = set()
    rows = {}
    for P, t_fix in problems:
        kind = type(P.object.shape).__name__
        for name, make in cases(P, t_fix):
            for sel in SELECTIONS:
                Q = P.with_settings(selection=sel)
                fn = make(Q)
                if fn is None:
                    continue
                if (kind, name, sel) not in warmed:
                    fn()
                    warmed.add((kind, name, sel))
                t0 = time.perf_counter()
                plan = fn()
                dt = time.perf_counter() - t0
                rows.setdefault((name, sel), []).append((dt, plan))
    print("| case | selection | plans | median [ms] | p95 [ms] | median spread [mm] | robust differs | "
          "spread ratio where it differs | median dE [J] |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, _ in cases(*problems[0]):
        for sel in SELECTIONS:
            r = rows.get((name, sel), [])
            if not r:
                continue
            t = np.array([x[0] for x in r]) * 1e3
            ok = [x[1] for x in r if x[1].ok]
            spread = np.median([p.spread for p in ok]) * 1e3 if ok else float("nan")
            differs = de = ratio = ""
            if sel == "robust":
                pairs = [(a[1], b_[1]) for a, b_ in zip(rows[(name, "min-energy")], r) if a[1].ok and b_[1].ok]
                diff = [(a, b_) for a, b_ in pairs if differ(a, b_)]
                differs = f"{len(diff)} / {len(pairs)}"
                de = f"{np.median([b_.energy - a.energy for a, b_ in diff]):.3f}" if diff else "0"
                ratio = f"{np.median([b_.spread / a.spread for a, b_ in diff]):.2f}" if diff else "1"
            print(f"| {name} | {sel} | {len(ok)} | {np.median(t):.2f} | {np.percentile(t, 95):.2f} | {spread:.1f} | "
                  f"{differs} | {ratio} | {de} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
