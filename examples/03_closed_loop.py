"""03 -- Algorithm 1 in a closed loop: camera, Kalman filter, planning while the ball flies.

Forty hand throws of the ping-pong ball (examples/fig8a_pingpong.toml) are simulated with air drag,
a noisy 150 fps camera and the arm's actuation errors (bat_opt.sim.world), estimated by the EKF
(bat_opt.sim.estimation) and batted by Algorithm 1 (bat_opt.sim.closed_loop) in both modes: plan-once (the
paper) and replan (re-plan the hit state every frame until the swing can no longer change). The
summary is counted in the categories of the paper's Table II; `bat-opt simulate` runs the same at
scale (see docs/measurements/ for 500 throws per object, planner and mode).

Run: MPLBACKEND=Agg python examples/03_closed_loop.py [N_THROWS]
"""

import sys
from pathlib import Path

from bat_opt import load_problem
from bat_opt.sim.closed_loop import LoopSettings, format_summary, simulate, summarize

N = int(sys.argv[1]) if len(sys.argv) > 1 else 40
P = load_problem(Path(__file__).resolve().parent / "fig8a_pingpong.toml").with_task(hit_time=None)
summaries = []
for mode in ("plan-once", "replan"):
    out, _ = simulate(P, N, seed=0, settings=LoopSettings(mode=mode), progress=False)
    summaries.append(summarize(out, mode))
print(f"{N} hand throws of the ping-pong ball, seed 0, default noise:\n")
print(format_summary(summaries, "ping-pong ball"))
print("""
Reading it: Table II's percentages count the throws that had a plan, as the paper's do. Replanning
uses the better estimates of the later frames, so the ball lands closer to the target (the median
error). Throws without a plan need more bat speed than the arm's limits Omega allow.""")
