"""What Coulomb friction at the bat does to the plans (docs/friction.md; the numbers: docs/measurements/2026-12-15-friction.md).

Part 1, planning: the examples and 300 seeded random problems (seed 11), each planned by the
discretised planner, the fixed-time NLP and the free-time NLP at mu = 0, 0.1, 0.3 and 0.5: how
many plans exist, how the energy changes against mu = 0 on the problems planned at both, whether
the NLP finds a plan wherever the discretised planner does and never costs more, and that every
plan re-simulates to within 1 mm of the target.

Part 2, closed loop (``--closed-loop``): Table II's success for the ball and the hexagon when the
truth has friction mu_true while the planner assumes none, against the planner that knows mu_true:
success over the planned throws (as Table II counts it) with its 95 % Wilson interval, the planned
fraction beside it; and the figure of success against mu_true for both.

    python benchmarks/friction.py [--closed-loop | --only-closed-loop] [--throws N] [--figure FILE]

BAT_OPT_QUICK=1: two examples, 5 random problems, mu in (0, 0.3), 4 throws.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bat_opt.analysis import compare                       # noqa: E402
from bat_opt.analysis.random_problems import random_problems  # noqa: E402
from bat_opt.model.constants import TARGET_TOL             # noqa: E402
from bat_opt.problem import load_problem                   # noqa: E402

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
EXAMPLES = ["fig5_6_ellipse", "fig7_polygon", "fig8a_pingpong", "fig8b_hexagon", "capsule"]
MUS = (0.0, 0.3) if QUICK else (0.0, 0.1, 0.3, 0.5)
PLANNERS = ("discretised", "nlp", "nlp-free-time")


def problems(mu):
    names = EXAMPLES[:2] if QUICK else EXAMPLES
    base = [load_problem(ROOT / "examples" / f"{n}.toml") for n in names]
    base += random_problems(5 if QUICK else 300, 11, version=1)
    return [P.with_task(friction=mu) for P in base]


def planning(workers):
    print("## Part 1: planning with friction (examples + random problems, seed 11)\n")
    results = {}
    for mu in MUS:
        t0 = time.perf_counter()
        rows, plans = compare.run(problems(mu), PLANNERS, progress=False, workers=workers)
        results[mu] = plans
        print(f"mu = {mu}: {len(rows) // len(PLANNERS)} problems in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    names = sorted({k[0] for k in results[MUS[0]]})

    class _None:        # compare.run skips the fixed-time NLP where the discretised planner has no hit time
        ok, energy, target_error, solve_time_s = False, math.nan, math.nan, math.nan

    for R in results.values():
        for n in names:
            for pl in PLANNERS:
                R.setdefault((n, pl), _None())
    print("| mu | planner | plans | energy vs mu = 0 [J], median (planned at both) | both | "
          "worst re-simulated miss [mm] | median solve [ms] |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for mu in MUS:
        for pl in PLANNERS:
            ok = [n for n in names if results[mu][(n, pl)].ok]
            both = [n for n in ok if results[0.0][(n, pl)].ok]
            dE = [results[mu][(n, pl)].energy - results[0.0][(n, pl)].energy for n in both]
            miss = max((results[mu][(n, pl)].target_error for n in ok), default=math.nan)
            t = np.nanmedian([results[mu][(n, pl)].solve_time_s for n in names]) * 1e3
            med = f"{np.median(dE):+.3f}" if dE else "-"
            print(f"| {mu} | {pl} | {len(ok)}/{len(names)} | {med} | {len(both)} | {miss * 1e3:.1e} | {t:.1f} |")
    print("\n| mu | NLP vs discretised (same hit time): found where it found | higher energy | "
          "free-time vs discretised earliest: found | higher energy | plans beyond 1 mm |")
    print("|---:|---:|---:|---:|---:|---:|")
    for mu in MUS:
        R = results[mu]
        d_ok = [n for n in names if R[(n, "discretised")].ok]
        nlp_found = sum(R[(n, "nlp")].ok for n in d_ok)
        nlp_worse = sum(R[(n, "nlp")].ok and R[(n, "nlp")].energy > R[(n, "discretised")].energy + 1e-9 for n in d_ok)
        ft_found = sum(R[(n, "nlp-free-time")].ok for n in d_ok)
        ft_worse = sum(R[(n, "nlp-free-time")].ok and R[(n, "nlp-free-time")].energy
                       > R[(n, "discretised")].energy + 1e-9 for n in d_ok)
        beyond = sum(p.ok and not p.target_error <= TARGET_TOL for p in R.values())
        print(f"| {mu} | {nlp_found}/{len(d_ok)} | {nlp_worse} | {ft_found}/{len(d_ok)} | {ft_worse} | {beyond} |")
    modes = {}
    for mu in MUS[1:]:
        for (n, pl), p in results[mu].items():
            if p.ok and pl == "nlp":
                modes.setdefault(mu, {}).setdefault(p.impact_mode, 0)
                modes[mu][p.impact_mode] += 1
    print("\nimpact modes of the nlp plans: " + "; ".join(
        f"mu = {mu}: " + ", ".join(f"{k} {v}" for k, v in sorted(m.items())) for mu, m in modes.items()))
    return results


#: Part 2's table header: success over the planned throws (Table II's count, as in the docs'
#: Table II and simulate), the planned fraction beside it
CLOSED_LOOP_HEADER = ("| object | mu_true | planner assumes | planned | success of planned [95 % CI] | close | "
                      "missed target | missed object | no plan | misses charged to the impact model |")


def closed_loop_row(label, mu_true, assumed, outcomes):
    """One row of Part 2's table from a run's outcomes, and the (success rate, 95 % interval) of
    the planned throws for the figure: the one definition of success (bat_opt.sim.closed_loop's
    summarize, success_text), the planned fraction beside it."""
    from bat_opt.sim.closed_loop import planned_text, success_text, summarize

    s = summarize(outcomes)
    t, n, k = s["table_ii"], s["planned"], s["success"]["count"]
    impact = sum(o.source == "impact model" for o in outcomes)
    row = (f"| {label} | {mu_true} | {assumed} | {planned_text(n, s['throws'])} | {success_text(k, n)} | "
           f"{t['close']['count']} | {t['missed target']['count']} | {t['missed object']['count']} | "
           f"{s['throws'] - n} | {impact} |")
    return row, (s["success"]["of_planned"], *s["success"]["ci95"])


def closed_loop(throws, workers, figure, seed=0):
    """Part 2: Table II under a truth that has friction (every other realistic source off, so the
    only thing the planner can get wrong is mu), plan-once, for the ball and the hexagon."""
    from dataclasses import replace

    from bat_opt.sim.worlds import Sim
    from bat_opt.sim.closed_loop import LoopSettings, simulate
    from bat_opt.sim.truth import realistic

    off = Sim(drag_spread=0.0, magnus=0.0, camera_latency=0.0, calibration_offset=0.0, calibration_rotation=0.0,
              frame_jitter=0.0, drop=0.0)
    print(f"\n## Part 2: closed loop, plan-once, {throws} throws each (seed {seed}); the truth's friction mu_true, "
          "every other realistic source off; success over the planned throws\n")
    print(CLOSED_LOOP_HEADER)
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    curve = {}
    objects = [("ball", "fig8a_pingpong"), ("hexagon", "fig8b_hexagon")]
    truths = (0.0, 0.3) if QUICK else (0.0, 0.1, 0.3, 0.5)
    # Table II's rows first (mu_true = 0 and 0.3, both objects), then the figure's other points (ball)
    runs = [(lab, f, m, a) for lab, f in objects for m in (0.0, 0.3) for a in sorted({0.0, m})]
    runs += [("ball", "fig8a_pingpong", m, a) for m in truths if m not in (0.0, 0.3) for a in (0.0, m)]
    for label, f, mu_true, assumed in runs:
        base = load_problem(ROOT / "examples" / f"{f}.toml").with_task(hit_time=None)
        t0 = time.perf_counter()
        s = replace(LoopSettings(mode="plan-once"), truth=realistic(replace(off, mu=mu_true), seed))
        out, _ = simulate(base.with_task(friction=assumed), throws, seed=seed, settings=s, workers=workers,
                          progress=False)
        row, point = closed_loop_row(label, mu_true, assumed, out)
        print(row, flush=True)
        curve[(label, mu_true, "knows mu" if assumed == mu_true else "assumes 0")] = point
        print(f"{label} mu_true {mu_true} assumed {assumed}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if figure:
        plot_curve(curve, throws, figure)


def curve_from_table(text: str) -> tuple[dict, int]:
    """Part 2's points, {(object, mu_true, "knows mu" | "assumes 0"): (rate, lo, hi)}, and the throws
    a row, read back from a table this script printed (docs/measurements/2026-12-15-friction.md, say): the figure can be
    redrawn without re-running the 500-throw rows."""
    from bat_opt.sim.closed_loop import wilson

    curve, throws = {}, 0
    for line in text.splitlines():
        m = re.match(r"\| (\w+) \| ([\d.]+) \| ([\d.]+) \| (\d+)/(\d+) \([^)]*\) \| (\d+)/(\d+) = ", line)
        if not m:
            continue
        label, mu_true, assumed = m[1], float(m[2]), float(m[3])
        throws, k, n = int(m[5]), int(m[6]), int(m[7])
        lo, hi = wilson(k, n)
        curve[(label, mu_true, "knows mu" if assumed == mu_true else "assumes 0")] = (k / n, lo, hi)
    if not curve:
        raise SystemExit("no Part 2 rows (| object | mu_true | planner assumes | planned | success ...) in the table")
    return curve, throws


def plot_curve(curve: dict, throws: int, figure) -> None:
    """The ball's success of planned throws against mu_true, one line per planner assumption."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for who, style in (("assumes 0", "o--"), ("knows mu", "s-")):
        pts = sorted((m, v) for (lab, m, w), v in curve.items() if lab == "ball" and (w == who or m == 0.0))
        m = [p[0] for p in pts]
        y = np.array([p[1][0] for p in pts]) * 100
        # (at 100 % the interval's upper end can round to just below the rate: no negative bar)
        err = np.maximum(np.array([[p[1][0] - p[1][1], p[1][2] - p[1][0]] for p in pts]).T * 100, 0.0)
        ax.errorbar(m, y, yerr=err, fmt=style, capsize=3, label=f"planner {who}")
    ax.set_xlabel("truth's friction coefficient mu_true")
    ax.set_ylabel("success of planned throws [%] (95 % Wilson interval)")
    ax.set_title(f"Ping-pong ball, plan-once, {throws} throws per point")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(figure)
    print(f"\nfigure: {figure}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--closed-loop", action="store_true", help="also run Part 2 (Table II with friction)")
    ap.add_argument("--only-closed-loop", action="store_true", help="run Part 2 only")
    ap.add_argument("--throws", type=int, default=4 if QUICK else 500)
    ap.add_argument("--figure", default=None, help="PNG of the ball's success against mu_true (Part 2)")
    ap.add_argument("--figure-from", type=Path, default=None, metavar="TABLE.md",
                    help="redraw --figure from a Part 2 table this script printed (docs/measurements/2026-12-15-friction.md, say), no run")
    args = ap.parse_args(argv)
    if args.figure_from:
        curve, throws = curve_from_table(args.figure_from.read_text())
        plot_curve(curve, throws, args.figure or "friction_success.png")
        return 0
    if not args.only_closed_loop:
        planning(args.workers)
    if args.closed_loop or args.only_closed_loop:
        closed_loop(args.throws, args.workers, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
