"""Issue 12's evidence from one seeded script (docs/truth.md): the closed loop on the paper's ball
(examples/fig8a_pingpong.toml) and hexagon (examples/fig8b_hexagon.toml) under the ideal and the
realistic truth (the MuJoCo arm, the flight and camera errors of each problem's [sim] table).

    python benchmarks/truth_table.py [--throws 500] [--sens-throws 100] [--seed 0] [--workers 2]
                                     [--parts table,robust,sensitivity] [--cache FILE] [--figure FILE]

Parts, each on the same seeded throws (so the same throws, calibration draw, drag factors and
jitter under every configuration: common random numbers):

* ``table``: Table II for both objects, plan-once and replan, under ``ideal`` and ``realistic``,
  min-energy selection: the counts over the planned throws (as the paper counts them) with the
  success rate's 95 % Wilson interval, the throws without a plan, the median target error, the
  misses by source (docs/truth.md, "Which source caused a miss") and the planning time per frame
  (median / p95, wall time);
* ``robust``: the realistic rows again with ``[planner] selection = "robust"``, beside the
  min-energy ones: success with intervals, the paired difference over the throws both planned
  (a 95 % bootstrap interval over throws), how many hit states differ, the misses by source and
  the planning time per frame of each selection;
* ``timing``: the planning time per frame of each choice, side by side in this process (replan,
  ``--timing-throws`` throws, each throw under every choice in turn): the run's own per-frame
  times come from worker processes sharing the machine;
* ``sensitivity``: the ball, replan, realistic, each error source scaled by 0, 0.5, 1 and 2 times
  its default with the others at their defaults (the arm: "ideal" for 0, MuJoCo for 1): a table
  and the figure ``--figure`` (success with its interval against the scale, one line a source).

Runs are cached in ``--cache`` (JSON, keyed by configuration, throws and seed), so an
interrupted run continues and the tables can be printed again without simulating
(``--workers`` does not change a result: every throw has its own seed). BAT_OPT_QUICK=1 (the
smoke test): 1 throw a run, the timing table for the ball only and without its warm-up, one
sensitivity source at two scales, no figure unless asked.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bat_opt.problem import load_problem  # noqa: E402
from bat_opt.sim import MODES  # noqa: E402
from bat_opt.sim import world  # noqa: E402
from bat_opt.sim.closed_loop import (LoopSettings, miss_source, planned_text, run_throw, simulate_settings,  # noqa: E402
                                     success_text, summarize, wilson)
from bat_opt.sim.truth import with_truth  # noqa: E402
from bat_opt.sim.worlds import TRUTHS, Sim, World, world_for  # noqa: E402

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
OBJECTS = {"ball": "fig8a_pingpong.toml", "hexagon": "fig8b_hexagon.toml"}
#: the [sim] fields that size an error source (arm is a choice, mu the truth's friction: 0 by default)
SOURCES = [f.name for f in fields(Sim) if f.name not in ("arm", "mu")]
SCALES = (0.0, 1.0) if QUICK else (0.0, 0.5, 1.0, 2.0)
PAPER = {"ball": ("ping-pong ball", "20 (33.3 %)", "10 (16.7 %)", "19 (31.7 %)", "11 (18.3 %)"),
         "hexagon": ("cork hexagon", "15 (48.4 %)", "4 (12.9 %)", "8 (25.8 %)", "4 (12.9 %)")}


# --- runs, cached ----------------------------------------------------------------------------

class Runs:
    """Closed-loop runs keyed by configuration, cached in a JSON file."""

    def __init__(self, path: Path | None, throws: int, seed: int, workers: int):
        self.path, self.throws, self.seed, self.workers = path, throws, seed, workers
        self.data = json.loads(path.read_text()) if path and path.exists() else {}

    def get(self, obj: str, truth: str, modes, selection="min-energy", sim: dict | None = None,
            throws: int | None = None, policy: str = "earliest", arm_std=None) -> dict:
        """{mode: run record} of the closed loop on ``obj`` under ``truth`` with ``selection``,
        the scan ``policy``, the [sim] fields ``sim`` changed from the example's and, if given,
        the robust cost's tracking standard deviations ``arm_std`` (theta, theta_dot)."""
        n = throws or self.throws
        choice = selection if policy == "earliest" else f"{selection}/{policy}"
        if arm_std is not None:
            choice += "/arm_std=" + ",".join(f"{v:g}" for v in arm_std)
        out, todo = {}, []
        for m in modes:
            key = json.dumps([obj, truth, m, choice, sorted((sim or {}).items()), n, self.seed])
            if key in self.data:
                out[m] = self.data[key]
            else:
                todo.append((m, key))
        if todo:
            P = load_problem(ROOT / "examples" / OBJECTS[obj]).with_task(hit_time=None)
            P = P.with_settings(selection=selection, policy=policy)
            if arm_std is not None:
                P = P.with_uncertainty(None, np.diag(np.square(arm_std)).tolist())
            world = world_for(truth)
            if sim:
                world = replace(world, sim=replace(world.sim, **sim))
            settings = [with_truth(LoopSettings(mode=m), world, self.seed) for m, _ in todo]
            t0 = time.perf_counter()
            outs, _ = simulate_settings(P, n, self.seed, settings, workers=self.workers, progress=False)
            wall = time.perf_counter() - t0
            for (m, key), o in zip(todo, outs):
                self.data[key] = out[m] = record(o, m, wall / len(todo))
            if self.path:
                self.path.write_text(json.dumps(self.data))
        return out


def record(outcomes, mode: str, wall: float) -> dict:
    """What the tables need of one run: the summary, and per throw its plan, category, miss
    source and hit state (to pair two selections' throws)."""
    return {"summary": summarize(outcomes, mode), "wall_s": wall,
            "throws": [{"planned": bool(o.planned), "category": o.category, "source": miss_source(o),
                        "error": o.target_error if math.isfinite(o.target_error) else None,
                        "state": np.hstack([o.t_hit, *o.commanded]).tolist() if o.planned else None}
                       for o in outcomes]}


# --- printing --------------------------------------------------------------------------------

def success_cell(s: dict) -> str:
    """k/n = p % [lo, hi]: success over the planned throws, as simulate and sweep write it (from
    the counts, so that cached runs of older summaries print too)."""
    return success_text(s["table_ii"]["success"]["count"], s["planned"])


def planned_cell(s: dict) -> str:
    """n/N (p %): the planned fraction, the success's denominator."""
    return planned_text(s["planned"], s["throws"])


def sources_cell(s: dict) -> str:
    return ", ".join(f"{a} {b}" for a, b in sorted(s["miss_sources"].items())) or "none"


def error_cell(s: dict) -> str:
    e = s["median_target_error_m"]
    return f"{e * 100:.1f} cm" if math.isfinite(e) else "none"


def time_cell(s: dict) -> str:
    p = s["planning_time_ms"]
    return f"{p['median']:.2f} / {p['p95']:.2f} ms"


def table(runs: Runs, objects) -> None:
    print(f"### Table II: ideal and realistic truth ({runs.throws} throws per object, seed {runs.seed}, "
          f"discretised planner, min-energy selection)")
    print()
    print("| object | truth | mode | missed object | missed target | close | success [95 % CI] | planned | "
          "median error | misses by source | planning per frame, median / p95 |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---|---:|")
    for obj in objects:
        for truth in TRUTHS:
            res = runs.get(obj, truth, MODES)
            for mode in MODES:
                s = res[mode]["summary"]
                t = s["table_ii"]
                pct = lambda c: f"{t[c]['count']} ({t[c]['percent']:.1f} %)" if s["planned"] else "0"
                print(f"| {obj} | {truth} | {mode} | {pct('missed object')} | {pct('missed target')} | "
                      f"{pct('close')} | {success_cell(s)} | {planned_cell(s)} | "
                      f"{error_cell(s)} | {sources_cell(s)} | {time_cell(s)} |")
        name, *cells = PAPER[obj]
        print(f"| paper, {name} (real robot) | | | {' | '.join(cells)} | | | | |")
    print()


def paired(a: list, b: list, rng) -> tuple[int, float, float, float, int]:
    """Over the throws both runs planned: (n, success difference b - a, its 95 % bootstrap interval
    over throws, hit states that differ)."""
    both = [(x, y) for x, y in zip(a, b) if x["planned"] and y["planned"]]
    if not both:
        return 0, math.nan, math.nan, math.nan, 0
    d = np.array([(y["category"] == "success") - (x["category"] == "success") for x, y in both], float)
    boot = d[rng.integers(0, len(d), (4000, len(d)))].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    differ = sum(max(abs(u - v) for u, v in zip(x["state"], y["state"])) > 1e-6 for x, y in both)
    return len(d), float(d.mean()), float(lo), float(hi), differ


#: the hit-state choices compared under the realistic truth: (label, selection, policy). The
#: loop's "min-energy" policy takes the least cost over the first slice of hit times it scans
#: (LoopSettings.hit_times_per_frame = 16, 80 ms) that has a feasible state, instead of
#: Algorithm 1's earliest hit time: a look-ahead that gives the robust choice hit times to choose
#: from. The look-ahead runs in replan mode only (the mode the loop would use it in; it halves the
#: benchmark's time)
CHOICES = (("min-energy", "min-energy", "earliest", MODES), ("robust", "robust", "earliest", MODES),
           ("min-energy, look-ahead", "min-energy", "min-energy", ("replan",)),
           ("robust, look-ahead", "robust", "min-energy", ("replan",)))
#: the hexagon's robust choice again with the robust cost's tracking error sized to what MuJoCo's
#: arm shows at the hexagon's touch (theta2 27-43 mrad, theta2_dot up to 0.28 rad/s off; docs/measurements/2026-12-15-truth-table.md):
#: does a larger tracking covariance make robust selection help it? (replan, hexagon only)
SIZED = ("robust, tracking sized", "robust", "earliest", ("replan",))
SIZED_ARM_STD = (7e-3, 35e-3, 0.06, 0.2)


def robust(runs: Runs, objects) -> None:
    print(f"### Robust against min-energy selection, realistic truth ({runs.throws} throws, seed {runs.seed}, "
          "the same throws)")
    print()
    print("| object | mode | choice | success [95 % CI] | planned | median error | misses by source | "
          "planning per frame, median / p95 |")
    print("|---|---|---|---:|---:|---:|---|---:|")
    pairs = []
    for obj in objects:
        choices = CHOICES + ((SIZED,) if obj == "hexagon" else ())
        res = {label: runs.get(obj, "realistic", modes, selection=sel, policy=pol,
                               arm_std=SIZED_ARM_STD if label == SIZED[0] else None)
               for label, sel, pol, modes in choices}
        for mode in MODES:
            for label, *_, modes in choices:
                if mode not in modes:
                    continue
                s = res[label][mode]["summary"]
                print(f"| {obj} | {mode} | {label} | {success_cell(s)} | {planned_cell(s)} | {error_cell(s)} | "
                      f"{sources_cell(s)} | {time_cell(s)} |")
            ref = res["min-energy"][mode]["throws"]
            for label, *_, modes in choices[1:]:
                if mode in modes:
                    pairs.append((obj, mode, label, paired(ref, res[label][mode]["throws"], np.random.default_rng(0))))
    print()
    print("| object | mode | choice | planned by both | success, choice - min-energy [95 % bootstrap CI] | "
          "hit states that differ |")
    print("|---|---|---|---:|---:|---:|")
    for obj, mode, label, (n, d, lo, hi, differ) in pairs:
        cell = f"{100 * d:+.1f} points [{100 * lo:+.1f}, {100 * hi:+.1f}]" if n else "none"
        print(f"| {obj} | {mode} | {label} | {n} | {cell} | {differ} of {n} |")
    print()


def timing(objects, throws: int, seed: int) -> None:
    """Planning time per frame of each choice, side by side: in this process, replan mode, each
    throw run under every choice back to back (so a slow spell of the machine hits all alike),
    after one untimed warm-up throw under each."""
    print(f"### Planning time per frame, side by side (realistic truth, replan, {throws} throws per object, "
          f"seed {seed}, one process, each throw under every choice in turn; wall time)")
    print()
    print("| object | choice | frames | median [ms] | p95 [ms] | max [ms] |")
    print("|---|---|---:|---:|---:|---:|")
    for obj in objects:
        P0 = load_problem(ROOT / "examples" / OBJECTS[obj]).with_task(hit_time=None)
        probs = [P0.with_settings(selection=sel, policy=pol) for _, sel, pol, _ in CHOICES]
        sets = [with_truth(LoopSettings(mode="replan"), World(), seed) for P in probs]
        hand = world.random_hand_throws(np.random.default_rng(seed), throws, around=P0)
        frames = [[] for _ in CHOICES]
        for P, S in zip(probs, sets) if not QUICK else ():   # warm-up: CasADi's miss Jacobian and the
            run_throw(P, hand[0], S, seed * 1_000_003, 0)                # caches are built untimed
        for i, h in enumerate(hand):
            for j, (P, S) in enumerate(zip(probs, sets)):
                frames[j] += run_throw(P, h, S, seed * 1_000_003 + i, i).planning_times
        for (label, *_), f in zip(CHOICES, frames):
            f = np.array(f) * 1e3
            print(f"| {obj} | {label} | {len(f)} | {np.median(f):.2f} | {np.percentile(f, 95):.2f} | {f.max():.2f} |")
    print()


def sensitivity_points(runs: Runs, sources, throws: int):
    """{source: [(scale, summary)]} for the ball, replan, realistic."""
    base = runs.get("ball", "realistic", ["replan"], throws=throws)["replan"]["summary"]
    out = {"arm (ideal / MuJoCo)": [(0.0, runs.get("ball", "realistic", ["replan"], sim={"arm": "ideal"},
                                                   throws=throws)["replan"]["summary"]), (1.0, base)]}
    for src in sources:
        pts = []
        for k in SCALES:
            s = base if k == 1.0 else runs.get("ball", "realistic", ["replan"], throws=throws,
                                                sim={src: k * getattr(Sim(), src)})["replan"]["summary"]
            pts.append((k, s))
        out[src] = pts
    return out


def sensitivity(runs: Runs, sources, throws: int, figure: Path | None) -> None:
    pts = sensitivity_points(runs, sources, throws)
    print(f"### Sensitivity: the ball, replan, realistic truth, one source scaled ({throws} throws a point, "
          f"seed {runs.seed}; the others at their defaults; success k/n over the n planned of the {throws} throws)")
    print()
    print("| source (default) | " + " | ".join(f"x {k:g}" for k in SCALES) + " |")
    print("|---|" + "---:|" * len(SCALES))
    for src, row in pts.items():
        default = "" if src.startswith("arm") else f" ({getattr(Sim(), src):g})"
        cells = {k: success_cell(s) for k, s in row}
        print(f"| {src}{default} | " + " | ".join(cells.get(k, "") for k in SCALES) + " |")
    print()
    if figure:
        plot(pts, figure, throws, runs.seed)
        print(f"figure: {figure}")
        print()


def plot(pts, path: Path, throws: int, seed: int) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for i, (src, row) in enumerate(pts.items()):
        ks = np.array([k for k, _ in row]) + (i - len(pts) / 2) * 0.012
        p, lo, hi = [], [], []
        for _, s in row:
            n, k = s["planned"], s["table_ii"]["success"]["count"]
            a, b = wilson(k, n)
            p.append(100 * k / n), lo.append(100 * (k / n - a)), hi.append(100 * (b - k / n))
        ax.errorbar(ks, p, yerr=[lo, hi], marker="o", capsize=3, label=src,
                    linestyle="--" if src.startswith("arm") else "-")
    ax.set_xlabel("scale of the source's default size (the others at their defaults)")
    ax.set_ylabel("success over planned throws [%]")
    ax.set_xticks(SCALES)
    ax.set_title(f"Ping-pong ball, replan, realistic truth: {throws} throws a point, seed {seed} (95 % Wilson)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--throws", type=int, default=1 if QUICK else 500)
    ap.add_argument("--sens-throws", type=int, default=1 if QUICK else 100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1 if QUICK else 2)
    ap.add_argument("--objects", default=",".join(OBJECTS))
    ap.add_argument("--timing-throws", type=int, default=1 if QUICK else 40)
    ap.add_argument("--parts", default="table,robust,timing,sensitivity")
    ap.add_argument("--cache", type=Path, default=None, help="JSON file of runs (read, then extended)")
    ap.add_argument("--figure", type=Path, default=None if QUICK else ROOT / "docs/figures/sensitivity.png")
    args = ap.parse_args(argv)
    runs = Runs(args.cache, args.throws, args.seed, args.workers)
    objects = args.objects.split(",")
    parts = args.parts.split(",")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"{args.workers} workers")
    print()
    t0 = time.perf_counter()
    if "table" in parts:
        table(runs, objects)
    if "robust" in parts:
        robust(runs, objects)
    if "timing" in parts:
        timing(objects[:1] if QUICK else objects, args.timing_throws, args.seed)
    if "sensitivity" in parts:
        sensitivity(runs, SOURCES[:1] if QUICK else SOURCES, args.sens_throws, args.figure)
    print(f"<!-- {time.perf_counter() - t0:.0f} s (cached runs are not re-run) -->")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
