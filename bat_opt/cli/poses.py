"""``bat-opt poses``: the feasible arm poses at a hit time (Fig. 5)."""

from __future__ import annotations

import json

import numpy as np

from bat_opt.cli.common import (EXIT_INFEASIBLE, EXIT_OK, MAX_PLOT_TIMES, UsageError, as_flag, check_plot_path, load,
                                model_args, problem_arg, save, say)

NAME = "poses"
HELP = "list the feasible poses at a hit time (Fig. 5)"


def add_arguments(p) -> None:
    """The options of ``bat-opt poses``."""
    problem_arg(p)
    p.add_argument("--time", type=float, required=True, metavar="T", help="hit time [s]")
    model_args(p, skip=("--policy",))   # poses scans no hit times: no policy to choose
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="draw the Fig. 5-style feasible poses over a range of times")
    p.add_argument("--plot-times", type=float, nargs=3, metavar=("START", "END", "COUNT"),
                   help=f"times drawn by --plot, COUNT <= {MAX_PLOT_TIMES} (default: 12 times across the reach window)")


def run(args) -> int:
    """List the feasible poses at one hit time (both Theta_2 branches) and draw Fig. 5."""
    if args.selection:
        raise UsageError(f"--selection {args.selection}: does not apply to poses, which lists every feasible pose "
                         f"without choosing one")
    # the poses are the geometry's ((16)-(19), (13), (14), the joint ranges), found without joint
    # rates: what acts only on the rates, the swing or the choice would be silently ignored
    for flag, value, why in (("--brake", "" if args.brake else None, "the follow-through check acts on the joint "
                              "rates of a hit state"),
                             ("--swing-model", args.swing_model, "the swing model bounds the joint rates, (29)"),
                             ("--impact", args.impact, "the impact model sets the batting velocity v_bn and the "
                              "rates, not which poses reach the target ((13), (14))"),
                             ("--energy", args.energy, "the energy model ranks hit states, it does not remove poses")):
        if value is not None:
            raise UsageError(f"{flag}{' ' + value if value else ''}: does not apply to poses, which lists the "
                             f"feasible poses without their joint rates ({why})")
    problem = load(args)
    as_flag(lambda: problem.with_task(hit_time=args.time), "task", {"hit_time": args.time}, {"hit_time": "--time"})  # > tau_p
    check_plot_path(args.plot)
    if args.plot_times and not args.plot:
        raise UsageError("--plot-times: applies to --plot only; give --plot FILE")
    if args.plot_times:
        t0, t1, n = args.plot_times
        if not (1 <= n <= MAX_PLOT_TIMES and n == int(n) and t0 <= t1):
            raise UsageError(f"--plot-times {t0:g} {t1:g} {n:g}: need START <= END and a whole COUNT in "
                             f"[1, {MAX_PLOT_TIMES}]")
        as_flag(lambda: problem.with_task(hit_time=t0), "task", {"hit_time": t0}, {"hit_time": "--plot-times START"})
    from bat_opt.candidates import evaluate

    st = evaluate(problem, [args.time], branches=("standard", "mirrored"), velocities=False)
    x, y, vx, vy, phi, w = (float(v) for v in problem.flight.at(args.time))
    rows = [{"theta": [float(st.theta1[i]), float(st.theta2[i])],
             "branch": ("standard", "mirrored")[int(st.branch[i])],
             "contact": [float(st.px[i]), float(st.py[i])],
             "normal": [float(st.nx[i]), float(st.ny[i])],
             "v_bn": float(st.v_bn[i])} for i in np.argsort(st.theta1, kind="stable")]
    # one row per pose: the two roots of (12) give the same pose twice
    seen, poses = set(), []
    for r in rows:
        key = (round(r["theta"][0], 12), round(r["theta"][1], 12), r["branch"])
        if key not in seen:
            seen.add(key)
            poses.append({k: v for k, v in r.items() if k != "v_bn"})
    swing_branch = problem.branch
    in_branch = sum(r["branch"] == swing_branch for r in poses)
    other = "mirrored" if swing_branch == "standard" else "standard"
    if args.json:
        print(json.dumps({"problem": problem.name, "time": args.time,
                          "object": {"position": [x, y], "angle": phi},
                          "swing_branch": swing_branch, "poses_in_swing_branch": in_branch, "poses": poses,
                          "eliminated": {k: int(np.sum(v)) for k, v in st.removed.items()}}, indent=2))
    else:
        print(f"problem   {problem.name}")
        print(f"time      t = {args.time} s: object at ({x:.3f}, {y:.3f}) m, rotation {phi:.3f} rad")
        print(f"poses     {len(poses)} feasible pose(s) ((16)-(19), (13), (14), joint ranges), {in_branch} of them "
              f"in the {swing_branch} Theta_2 branch the swing runs in")
        if in_branch < len(poses):
            print(f"          the {len(poses) - in_branch} {other} pose(s) need the other branch (WAM joint 3 turned "
                  f"by pi: arm.theta2_branch), so `solve` does not use them")
        if poses:
            print(f"  {'theta1':>8} {'theta2':>8}  {'branch':<9} {'contact x':>9} {'contact y':>9}")
            step = max(1, len(poses) // 40)
            for r in poses[::step]:
                print(f"  {r['theta'][0]:8.3f} {r['theta'][1]:8.3f}  {r['branch']:<9} {r['contact'][0]:9.3f} {r['contact'][1]:9.3f}")
            if step > 1:
                print(f"  (every {step}th of {len(poses)} shown; --json lists all)")
    if args.plot:
        from bat_opt.candidates import scan_times
        from bat_opt.plotting import plot_poses

        if args.plot_times:
            t0, t1, n = args.plot_times
            times = np.linspace(t0, t1, int(n))
        else:
            times, window = scan_times(problem)
            times = np.linspace(times[0], times[-1], 12) if len(times) else np.array([args.time])
        say(args, save(plot_poses(problem, times), args.plot))
    # exit 1 when the swing has no pose to reach: the answer solve gives at this time
    return EXIT_OK if in_branch else EXIT_INFEASIBLE

