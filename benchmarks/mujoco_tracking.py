"""How far does the MuJoCo arm truth hit from the plan? Tracking errors at the hit, CPU time.

For the paper's examples (examples/*.toml) and N seeded random problems
(bat_opt.analysis.random_problems, seed 0): plan with the discretised planner, build the 500 Hz
commands (Ruckig swing, bat_opt.trajectory.commands.build_commands), and track them in MuJoCo
(bat_opt.sim.mujoco_arm.hit_state) until the bat first touches the object on its planned flight,
under three truths:

- ``ideal``: no damping, no armature, no latency, exact feed-forward (issue 12's test case);
- ``realistic``: the WAM of docs/truth.md (drive damping and armature, one cycle of command
  latency, the planner's feed-forward, libbarrett's gains, PD limit and velocity filter);
- ``realistic, ff x0.9``: the same with the feed-forward's masses and inertias 10 % low.

and, for the summary only, each error source of the realistic truth alone on top of the ideal one.

Per problem and truth: whether the bat touched the object on the bat, the contact time minus the
planned hit time, the largest joint-angle and joint-rate errors against the plan's hit state,
and the contact's distance along the bat from the planned one. Then the medians and maxima over
the problems, and the CPU time per simulated second (process time of the tracking runs / the
simulated time).

Run: python benchmarks/mujoco_tracking.py [N_RANDOM]
     (BAT_OPT_QUICK=1: the default problem and 1 random throw -- a smoke test of the script,
     tests/sim/test_mujoco_arm.py)
"""

import os
import sys
from pathlib import Path

import numpy as np

from bat_opt import default_problem, load_problem
from bat_opt.analysis.random_problems import random_problems
from bat_opt.planners import get_planner
from bat_opt.sim import mujoco_arm as M
from bat_opt.trajectory.commands import build_commands

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
N = int(sys.argv[1]) if len(sys.argv) > 1 else (1 if QUICK else 20)
EX = Path(__file__).resolve().parents[1] / "examples"

TRUTHS = {
    "ideal": M.Settings.ideal(),
    "realistic": M.Settings.realistic(),
    "realistic, ff x0.9": M.Settings.realistic(feedforward_scale=0.9),
}
#: one error source of the realistic truth at a time, on top of the ideal one (summary only)
SOURCES = {
    "latency only (1 cycle)": M.Settings.ideal(latency_cycles=1),
    "armature only (ff without it)": M.Settings.ideal(armature=M.WAM_ARMATURE, feedforward="planner"),
    "damping only (ff without it)": M.Settings.ideal(damping=M.WAM_DAMPING, feedforward="planner"),
    "velocity filter only": M.Settings.ideal(velocity_filter=M.WAM_VELOCITY_FILTER),
    "ff x0.9 only": M.Settings.ideal(feedforward="planner", feedforward_scale=0.9),
}


def main():
    # the default problem is examples/fig5_6_ellipse.toml
    problems = [default_problem()] if QUICK else [load_problem(p) for p in sorted(EX.glob("*.toml"))]
    problems += random_problems(N, seed=0, version=1)
    planner = get_planner("discretised")
    every = {**TRUTHS, **SOURCES}
    rows, cpu, sim_s, skipped = [], {k: 0.0 for k in every}, {k: 0.0 for k in every}, 0
    print("| problem | truth | touched | dt_hit [ms] | max dtheta [mrad] | max dtheta_dot [mrad/s] | da [mm] |")
    print("|---|---|---|---:|---:|---:|---:|")
    for P in problems:
        plan = planner.solve(P, planner.Options())
        if not plan.ok:
            skipped += 1
            continue
        C = build_commands(P, plan)
        if not C.made:
            skipped += 1
            continue
        a_plan = float(np.hypot(plan.contact_point[0] - P.arm.l1 * np.cos(plan.theta[0]),
                                plan.contact_point[1] - P.arm.l1 * np.sin(plan.theta[0])))
        for name, S in every.items():
            hit = M.hit_state(P.arm, C, P.flight, P.object.shape, S, until=plan.t_hit + 0.05,
                              theta2_range=P.theta2_limits, gravity=P.model.gravity)
            cpu[name] += hit.tracking.cpu_s
            sim_s[name] += hit.tracking.simulated_s
            on_bat = hit.touched and P.arm.l2 < hit.contact.a <= P.arm.l2 + P.arm.lb
            if hit.touched:
                dt = (hit.t_hit - plan.t_hit) * 1e3
                dth = float(np.max(np.abs(np.subtract(hit.theta, plan.theta)))) * 1e3
                dthd = float(np.max(np.abs(np.subtract(hit.theta_dot, plan.theta_dot)))) * 1e3
                da = (hit.contact.a - a_plan) * 1e3
            else:
                dt = dth = dthd = da = float("nan")
            rows.append((P.name, name, on_bat, dt, dth, dthd, da))
            if name in SOURCES:
                continue
            touched = "on bat" if on_bat else ("off bat" if hit.touched else "no")
            print(f"| {P.name} | {name} | {touched} | {dt:+.3f} | {dth:.3f} | {dthd:.3f} | {da:+.2f} |")
    print()
    print(f"{len(problems) - skipped} problems with a plan and commands ({skipped} without)")
    print()
    print("| truth | on bat | median / max dt_hit [ms] | median / max dtheta [mrad] | "
          "median / max dtheta_dot [mrad/s] | CPU per simulated second [s] |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in every:
        r = np.array([x[3:] for x in rows if x[1] == name], dtype=float)
        ok = sum(1 for x in rows if x[1] == name and x[2])
        med = np.nanmedian(np.abs(r), axis=0)
        mx = np.nanmax(np.abs(r), axis=0)
        print(f"| {name} | {ok}/{len(r)} | {med[0]:.3f} / {mx[0]:.3f} | {med[1]:.3f} / {mx[1]:.3f} | "
              f"{med[2]:.3f} / {mx[2]:.3f} | {cpu[name] / sim_s[name]:.3f} |")
    print()
    print(f"CPU per simulated second, all runs: {sum(cpu.values()) / sum(sim_s.values()):.3f} s "
          f"({sum(sim_s.values()):.2f} s simulated)")


if __name__ == "__main__":
    main()
