"""Issue 21's choice of flight estimator, by measurement, in one run (docs/closed-loop.md, "Which
filter"): the six-state filter with the nominal drag against the filters that estimate the throw's
drag factor as a state: the extended (``ekf``), the unscented (``ukf``) and the moving-horizon
(``mhe``, bat_opt.sim.mhe) estimator.

    python benchmarks/estimators.py [--throws 100] [--seed 0] [--workers 2] [--objects ball,hexagon]
                                    [--truth realistic] [--modes plan-once,replan]

For each object (examples/fig8a_pingpong.toml, fig8b_hexagon.toml) and each estimator, on the
same seeded throws (common random numbers: the same throws, drag draws, camera noise):

* the closed loop under ``--truth``: success over the planned throws with its 95 % Wilson interval,
  the prediction error at the hit (median / p95, the object's position on the flight the first
  plan and the commanded plan were made on, against the truth) and the drag factor's error, with
  the run-level timing calibration learning from the hits (bat_opt.sim.closed_loop.simulate_learning)
  as the loop does;
* the filter alone, in this process: the wall time of one frame's ``step`` (median / p95 over
  every frame of the first ``--cost-throws`` throws, the realistic camera's frames), without
  planning, so that the estimators' costs are compared on the same frames in one process.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bat_opt.model.drag import drag_for  # noqa: E402
from bat_opt.problem import load_problem  # noqa: E402
from bat_opt.sim import truth as truths  # noqa: E402
from bat_opt.sim import world  # noqa: E402
from bat_opt.sim.closed_loop import LoopSettings, simulate_learning, summarize  # noqa: E402
from bat_opt.sim.estimation import EKFConfig  # noqa: E402
from bat_opt.sim.filters import flight_filter  # noqa: E402
from bat_opt.sim.truth import with_truth  # noqa: E402
from bat_opt.sim.worlds import world_for  # noqa: E402

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
OBJECTS = {"ball": "fig8a_pingpong.toml", "hexagon": "fig8b_hexagon.toml"}
#: (label, [estimator] method, drag_factor_std or None for the problem's prior)
ESTIMATORS = (("nominal drag", "ekf", 0.0), ("ekf + drag factor", "ekf", None), ("ukf + drag factor", "ukf", None),
              ("mhe + drag factor", "mhe", None))


def with_estimator(P, method: str, std):
    est = replace(P.estimator, method=method, **({} if std is None else {"drag_factor_std": std}))
    return replace(P, estimator=est)


def frame_costs(problems, seed: int, throws: int, worldspec) -> list[np.ndarray]:
    """Wall time [s] of every frame's filter step, for each problem's estimator, over ``throws``
    throws of the loop's seeds: each throw's frames through every estimator in turn (so that the
    machine's load falls on all alike), after one warm-up throw."""
    P = problems[0]
    rng = np.random.default_rng(seed)
    hand = world.random_hand_throws(rng, throws + 1, around=P)
    settings = with_truth(LoopSettings(), worldspec, seed)
    drag = drag_for(P.object.shape, P.object.mass)
    times = [[] for _ in problems]
    for i, h in enumerate(hand):
        s = seed * 1_000_003 + i
        camera, true_drag, magnus = settings.camera, drag, 0.0
        if settings.truth is not None:
            tt = truths.throw_truth(P, settings.truth, drag, settings.camera, s)
            camera, true_drag, magnus = tt.camera, tt.drag, tt.magnus
        flight = world.DragFlight(h.state0, P.object.mass, true_drag, P.model.gravity, magnus=magnus)
        frames = camera.observe(flight, camera.frame_times(0.0, 0.6), np.random.default_rng(s))
        for j, Q in enumerate(problems):
            ekf = flight_filter(EKFConfig.for_problem(Q, settings.camera))
            for row in frames:
                t0 = time.perf_counter()
                ekf.step(float(row[0]), row[1:])
                if i:                                     # throw 0 warms up
                    times[j].append(time.perf_counter() - t0)
    return [np.array(t) for t in times]


def mm(s: dict) -> str:
    return f"{s['median'] * 1e3:.1f} / {s['p95'] * 1e3:.1f}" if s["n"] else "-"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--throws", type=int, default=2 if QUICK else 100)
    ap.add_argument("--cost-throws", type=int, default=2 if QUICK else 20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--objects", default="ball" if QUICK else "ball,hexagon")
    ap.add_argument("--truth", default="realistic")
    ap.add_argument("--modes", default="plan-once,replan")
    a = ap.parse_args(argv)
    modes = a.modes.split(",")
    worldspec = world_for(a.truth)
    print(f"# estimators: {a.throws} throws, seed {a.seed}, truth {a.truth}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores\n")
    print("| object | estimator | mode | success | prediction error at hit, first plan (median / p95, mm) | "
          "last plan | drag factor error, first / last plan (median) | filter step per frame (median / p95, us) |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for obj in a.objects.split(","):
        base = load_problem(ROOT / "examples" / OBJECTS[obj]).with_task(hit_time=None)
        problems = [with_estimator(base, method, std) for _, method, std in ESTIMATORS]
        costs = frame_costs(problems, a.seed, a.cost_throws, worldspec)
        for (label, _, _), P, cost in zip(ESTIMATORS, problems, costs):
            cost = cost * 1e6
            settings = [with_truth(LoopSettings(mode=m), worldspec, a.seed) for m in modes]
            outs, _, _ = simulate_learning(P, a.throws, a.seed, settings, workers=a.workers, progress=False)
            for m, o in zip(modes, outs):
                s = summarize(o, m)
                pe, de = s["prediction_error_at_hit_m"], s["drag_factor_error"]
                k, n = s["success"]["count"], s["planned"]
                lo, hi = s["success"]["ci95"]
                succ = f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" if n else "-"
                dfe = (f"{de['first_plan']['median']:.3f} / {de['last_plan']['median']:.3f}"
                       if de["first_plan"]["n"] else "-")
                print(f"| {obj} | {label} | {m} | {succ} | {mm(pe['first_plan'])} | {mm(pe['last_plan'])} | {dfe} | "
                      f"{np.median(cost):.0f} / {np.percentile(cost, 95):.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
