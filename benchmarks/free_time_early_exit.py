"""Benchmark: the evidence for nlp-free-time's early exit on infeasible problems
(formulations.free_time.RELAXATION).

Run:  python benchmarks/free_time_early_exit.py [N]      (N random problems per seed, default 1000)
      (BAT_OPT_QUICK=1: 15 problems of one seed -- a smoke test of the script)

For each random problem (bat_opt.analysis.random_problems, seeds 11 and 77) it runs nlp-free-time
twice in this process: with the early exit disabled (every start solved, as before it existed)
and as shipped. Where the starts' scan (150 samples) has no velocity-feasible state, it also
finds the smallest factor of Omega, Phi and the jerk limits (of 1.05 ... 100) at which the
scan has one. It prints how many plans the early exit loses (must be 0), how many problems it
ends early, the largest factor any plan needed, and the time of both on the problems without a
plan (CPU time of the thread, the machine being shared).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bat_opt import solve  # noqa: E402
from bat_opt.analysis.random_problems import random_problems  # noqa: E402
from bat_opt.candidates import evaluate, scan_times, time_chunks  # noqa: E402
from formulations import free_time  # noqa: E402

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
N = 15 if QUICK else (int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
SEEDS = (11,) if QUICK else (11, 77)
#: J: energies that differ by more count as changed (the NLPs' bound of issue 10; SQP's points vary by
#: about 1e-8 J with the history of its solver's memory)
ENERGY_TIE = 1e-6
FACTORS = (1.0, 1.05, 1.1, 1.2, 1.3, 1.5, 2.0, 3.0, 5.0, 10.0, 100.0)


def smallest_factor(P):
    """The smallest factor of FACTORS at which the starts' scan has a feasible state (None: none)."""
    Q = P.with_task(hit_time=None).with_settings(samples=free_time.START_SAMPLES)
    times, window = scan_times(Q)
    if window is None or len(times) == 0:
        return None
    for f in FACTORS:
        R = free_time.relaxed(Q, f)
        if any(evaluate(R, ch).feasible.any() for ch in time_chunks(R, times)):
            return f
    return None


def cpu(fn):
    c0 = time.thread_time()
    out = fn()
    return out, time.thread_time() - c0


def main():
    real = free_time._relaxed_feasible
    rows = []
    for seed in SEEDS:
        for k, P in enumerate(random_problems(N, seed, version=1)):
            free_time._relaxed_feasible = lambda *a: True          # the early exit off
            full, t_full = cpu(lambda: solve(P, "nlp-free-time"))
            free_time._relaxed_feasible = real
            fast, t_fast = cpu(lambda: solve(P, "nlp-free-time"))
            f = smallest_factor(P)
            rows.append((seed, k, full, fast, t_full, t_fast, f))
    lost = [(s, k) for s, k, a, b, *_ in rows if a.ok and not b.ok]
    changed = [(s, k) for s, k, a, b, *_ in rows if a.ok and b.ok and abs(a.energy - b.energy) > ENERGY_TIE]
    early = [r for r in rows if "no NLP solve was started" in r[3].reason]
    needed = [r[6] for r in rows if r[2].ok and r[6] is not None and r[6] > 1.0]
    none_full = [r[4] for r in rows if not r[2].ok]
    none_fast = [r[5] for r in rows if not r[2].ok]
    with_full = [r[4] for r in rows if r[2].ok]
    with_fast = [r[5] for r in rows if r[2].ok]
    ms = lambda x: f"median {np.median(x) * 1e3:.1f} ms, p95 {np.percentile(x, 95) * 1e3:.1f} ms" if x else "-"
    print(f"nlp-free-time early exit (RELAXATION = {free_time.RELAXATION:g}) on {len(rows)} random problems "
          f"(seeds {', '.join(map(str, SEEDS))}, {N} each)\n")
    print("| what | count |")
    print("|---|---:|")
    print(f"| plans with the early exit off | {sum(r[2].ok for r in rows)} |")
    print(f"| plans with the early exit | {sum(r[3].ok for r in rows)} |")
    print(f"| plans lost | {len(lost)} |")
    print(f"| energies changed (> {ENERGY_TIE:g} J) | {len(changed)} |")
    print(f"| plans found from velocity-infeasible starts only | {len(needed)} |")
    print(f"| largest relaxation such a plan's scan needed | "
          f"{max(needed) if needed else math.nan:g} |")
    print(f"| problems without a plan | {len(none_full)} |")
    print(f"| ... ended early | {len(early)} |")
    print(f"\nCPU time, problems without a plan: off {ms(none_full)}; with the exit {ms(none_fast)}")
    print(f"CPU time, problems with a plan: off {ms(with_full)}; with the exit {ms(with_fast)}")
    if lost or changed:
        print(f"LOST: {lost}; CHANGED: {changed}")
        sys.exit(1)


if __name__ == "__main__":
    main()
