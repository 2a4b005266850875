"""How many contact samples? Accuracy against speed of the discretised planner.

Run:  MPLBACKEND=Agg python benchmarks/sampling_tradeoff.py
      (BAT_OPT_QUICK=1: a few sample counts, one hit time per example, one run each -- a smoke
      test of the script, tests/test_benchmarks.py; its numbers mean nothing)

The planner samples the half of a smooth boundary whose normal has n_x > 0 at
PlannerSettings.samples points (Sec. III-E: "discretize the subdomain of the object's boundary").
The minimum-energy state usually sits on the edge of the feasible set, where E changes fast, so
the sample count sets how far above the continuous optimum the plan lands. For each N this plans
at fixed hit times on the smooth examples (the default ellipse of Figs. 5-6 and the ping-pong
ball of Fig. 8a) and prints
  * the planned energy minus that of a dense reference (N = 20000) at the same hit time
    ("none" where N finds no feasible state but the reference does),
  * the median wall time of one plan at one hit time over repeated runs, with the interquartile
    range (IQR) of those runs as the machine's noise.
Polygons are not sampled this way (their contacts are the vertices, each with a fan of
vertex_normals normals), so for Figs. 7 and 8b the same trade-off is shown for vertex_normals
against a reference of 1000.
"""

import os
import time
from pathlib import Path

import numpy as np

import bat_opt
from bat_opt.planners import discretised

HERE = Path(__file__).resolve().parents[1] / "examples"
SAMPLES = (25, 50, 100, 200, 400, 800, 1600, 3200)
REFERENCE = 20000
NORMALS = (3, 5, 11, 21, 51, 101, 201, 401)
NORMALS_REFERENCE = 1000
REPEATS = 31
TOLERANCES = (0.1, 0.05)  # J: energy errors the recommendation considers
SCAN_SAMPLES = (400, 1600, 3200)
#: BAT_OPT_QUICK=1: cut everything to a few runs (the recommendation needs N = 25, 400, 3200)
QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
if QUICK:
    SAMPLES, REFERENCE, NORMALS, REPEATS, SCAN_SAMPLES = (25, 400, 3200), 4000, (3, 11, 51), 1, (400,)


def timed_plan(problem, t, repeats):
    discretised.plan(problem, hit_time=t)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = discretised.plan(problem, hit_time=t)
        times.append(time.perf_counter() - t0)
    return plan, np.array(times)


def sweep(cases, key, values, reference):
    """cases: [(label, problem, hit times)]. Returns the table rows and the errors per value."""
    refs = {}
    for label, P, times in cases:
        for t in times:
            plan = discretised.plan(P.with_settings(**{key: reference}), hit_time=t)
            refs[label, t] = plan.energy if plan.ok else np.nan
    out = []
    for v in values:
        errs, runs = [], []
        for label, P, times in cases:
            Q = P.with_settings(**{key: v})
            for t in times:
                plan, dt = timed_plan(Q, t, REPEATS)
                runs.append(dt)
                ref = refs[label, t]
                errs.append(plan.energy - ref if plan.ok else (np.inf if np.isfinite(ref) else np.nan))
        all_runs = np.concatenate(runs)
        per_case = np.array([np.median(r) for r in runs])
        q1, q3 = np.percentile(all_runs, [25, 75])
        out.append((v, errs, float(np.median(per_case)), float(q3 - q1), float(np.median(all_runs))))
    return refs, out


def print_table(title, key, cases, refs, rows):
    cols = [f"{label} t={t:g}" for label, _, times in cases for t in times]
    print(title)
    print(f"| {key} | " + " | ".join(cols) + " | max dE [J] | median ms / hit time | IQR ms |")
    print("|---:|" + "---:|" * (len(cols) + 3))
    ref_cells = " | ".join(f"{refs[label, t]:.4f}" for label, _, times in cases for t in times)
    for v, errs, med, iqr, _ in rows:
        cells = " | ".join("none" if np.isinf(e) else ("-" if np.isnan(e) else f"{e:+.4f}") for e in errs)
        finite = [abs(e) for e in errs if np.isfinite(e)]
        worst = "inf" if any(np.isinf(e) for e in errs) else f"{max(finite):.4f}"
        print(f"| {v} | {cells} | {worst} | {med * 1000:.2f} | {iqr * 1000:.2f} |")
    print(f"| reference E [J] | {ref_cells} | | | |\n")


def recommend(rows, tol):
    ok = [(v, med) for v, errs, med, _, _ in rows if all(np.isfinite(e) and abs(e) <= tol for e in errs)]
    return ok[0] if ok else None


def scan_cost(problem, n, repeats=1 if QUICK else 7):
    """Median wall time of a full 'earliest' scan with n samples (a scan batches its hit times,
    so there the cost grows with n almost linearly)."""
    Q = problem.with_settings(samples=n)
    discretised.plan(Q)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = discretised.plan(Q)
        t.append(time.perf_counter() - t0)
    return float(np.median(t)), plan


def main():
    default = bat_opt.default_problem()
    ball = bat_opt.load_problem(HERE / "fig8a_pingpong.toml")
    smooth = [("ellipse", default, (0.38, 0.39, 0.425, 0.45)), ("ball", ball, (0.45, 0.49))]
    if QUICK:
        smooth = [(label, P, times[:1]) for label, P, times in smooth]
    print(f"Energy error of the plan (E(N) - E(N = {REFERENCE}), J) at fixed hit times, and the median time of one\n"
          f"plan at one hit time over {REPEATS} runs (median over the cases; IQR over all runs). The default\n"
          f"problem is also examples/fig5_6_ellipse.toml.\n")
    refs, rows = sweep(smooth, "samples", SAMPLES, REFERENCE)
    print_table("Smooth boundaries: planner.samples", "samples", smooth, refs, rows)

    poly = [("fig7", bat_opt.load_problem(HERE / "fig7_polygon.toml"), (0.415, 0.45, 0.54)),
            ("fig8b", bat_opt.load_problem(HERE / "fig8b_hexagon.toml"), (0.3, 0.31))]
    if QUICK:
        poly = [(label, P, times[:1]) for label, P, times in poly]
    prefs, prows = sweep(poly, "vertex_normals", NORMALS, NORMALS_REFERENCE)
    print_table(f"Polygons: planner.vertex_normals (reference {NORMALS_REFERENCE}; samples has no effect on them)",
                "vertex_normals", poly, prefs, prows)

    by_n = {v: (errs, med) for v, errs, med, _, _ in rows}
    scans = {n: scan_cost(default, n) for n in SCAN_SAMPLES}
    print("Reading the tables:")
    print(f"- The energy error falls roughly as 1/N but not monotonically: the samples are midpoints of\n"
          f"  N equal arcs, so a coarser grid can land closer to the edge of the feasible set by chance.\n"
          f"  Coarse grids also miss feasible hit times altogether ('none'), which moves the hit time the\n"
          f"  'earliest' scan picks.")
    print(f"- One plan costs about {by_n[25][1] * 1000:.1f} ms at N = 25 and {by_n[400][1] * 1000:.1f} ms at N = 400: up to a few\n"
          f"  hundred samples the fixed cost (flight, root finding, verification) dominates; it grows to\n"
          f"  {by_n[3200][1] * 1000:.1f} ms at N = 3200. Differences below the IQR column are noise.")
    print("- A scan batches its hit times, so there the cost does grow with N. The default problem's\n"
          "  'earliest' scan:")
    for n in SCAN_SAMPLES:
        cost, plan = scans[n]
        print(f"    N = {n:5d}: {cost * 1000:5.1f} ms, hit at t = {plan.t_hit:.3f} s with E = {plan.energy:.3f} J")
    worst400 = max((abs(e) for e in by_n[400][0] if np.isfinite(e)), default=float("nan"))
    print("- Recommendation:")
    for tol in TOLERANCES:
        r = recommend(rows, tol)
        print(f"    within {tol} J of the dense reference at every hit time here: "
              + (f"N = {r[0]} ({r[1] * 1000:.2f} ms per hit time)" if r else f"no N up to {SAMPLES[-1]}"))
    print(f"  The current default N = 400 is up to {worst400:.2f} J above the dense optimum. When planning at\n"
          f"  one hit time, N = 1600 costs about half a millisecond more and is the better choice. A full\n"
          f"  scan costs about linearly in N, so where its latency matters keep N = 400 for the scan and\n"
          f"  re-plan the chosen hit time with N = 1600-3200.")
    big = [e * v for v, errs, _, _, _ in rows if v >= 200 for e in errs if np.isfinite(e) and e > 0]
    if big:
        print(f"- For N >= 200 the error behaves like C / N with C = {np.median(big):.0f} J (median over the cases;\n"
              f"  spread {np.percentile(big, 25):.0f}..{np.percentile(big, 75):.0f} J): halving the error doubles the samples.")
    prec = recommend(prows, TOLERANCES[-1])
    p_by = {v: (errs, med) for v, errs, med, _, _ in prows}
    if prec:
        print(f"- Polygons: vertex_normals = {prec[0]} is within {TOLERANCES[-1]} J of {NORMALS_REFERENCE} normals at every\n"
              f"  hit time here ({prec[1] * 1000:.2f} ms).")
    else:
        worst = max((abs(e) for e in p_by[NORMALS[-1]][0] if np.isfinite(e)), default=float("nan"))
        print(f"- Polygons: even {NORMALS[-1]} normals per vertex are up to {worst:.2f} J above {NORMALS_REFERENCE} "
              f"({p_by[NORMALS[-1]][1] * 1000:.2f} ms per hit time),\n"
              f"  and the paper's 11 find no state at all at Fig. 7's printed t = 0.45. The fan is where a polygon's\n"
              f"  accuracy is decided: a few hundred normals per vertex cost little more than 11.")


if __name__ == "__main__":
    main()
