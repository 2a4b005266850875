"""``bat-opt export``: a plan as WAM joint commands (rest, swing, hit, follow-through)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bat_opt.cli.common import (EXIT_INFEASIBLE, EXIT_OK, UsageError, as_flag, check_plot_path, fmt_vec, load,
                                model_args, planner_arg, problem_arg, save)
from bat_opt.trajectory import GENERATORS
from bat_opt.trajectory.export import FORMATS

NAME = "export"
HELP = "turn a plan into WAM joint commands (rest, swing, hit, follow-through)"


def add_arguments(p) -> None:
    problem_arg(p)
    planner_arg(p)
    p.add_argument("--hit-time", type=float, metavar="T", help="plan for this hit time [s] (default: scan)")
    p.add_argument("--generator", default="ruckig", choices=tuple(GENERATORS),
                   help="swing generator (default ruckig: jerk-limited)")
    p.add_argument("--format", choices=FORMATS, help="default: from --out's extension, else csv")
    p.add_argument("--rate", type=float, metavar="HZ", help="control rate (default: [wam] rate, 500 Hz)")
    p.add_argument("--out", metavar="FILE", help="output file (default: standard output; npz needs a file)")
    p.add_argument("--plot", metavar="FILE", help="draw positions, velocities, accelerations and torques")
    model_args(p)


def run(args) -> int:
    from bat_opt import solve
    from bat_opt.trajectory.commands import build_commands
    from bat_opt.trajectory.export import render

    fmt = args.format
    if args.out:
        ext = Path(args.out).suffix.lstrip(".").lower()
        if fmt is None:
            fmt = ext if ext in ("csv", "json", "npz") else None
            if fmt is None:
                raise UsageError(f"--out {args.out}: cannot tell the format from {ext!r}; give --format csv|json|npz")
        if not Path(args.out).resolve().parent.exists():
            raise UsageError(f"--out {args.out}: directory does not exist")
    fmt = fmt or "csv"
    if fmt == "npz" and not args.out:
        raise UsageError("--format npz: needs --out FILE (binary)")
    if args.rate is not None and not 10 <= args.rate <= 10_000:
        raise UsageError(f"--rate {args.rate}: must be in [10, 10000] Hz")
    problem = load(args)
    if args.hit_time is not None:
        problem = as_flag(lambda: problem.with_task(hit_time=args.hit_time), "task", {"hit_time": args.hit_time})
    check_plot_path(args.plot)
    plan = solve(problem, args.planner)
    report = sys.stderr if not args.out else sys.stdout
    if not plan.ok:
        print(f"bat-opt: no plan to export ({plan.status.value}): {plan.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    cmd = build_commands(problem, plan, args.generator, rate=args.rate)
    if not cmd.made:
        print(f"bat-opt: no {args.generator} swing for the plan: {cmd.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    content = render(problem, plan, cmd, fmt)
    if args.out:
        mode = "wb" if isinstance(content, bytes) else "w"
        try:
            with open(args.out, mode) as f:
                f.write(content)
        except OSError as err:
            raise UsageError(f"--out {args.out}: cannot write ({err.strerror})") from None
    else:
        sys.stdout.write(content)
    print(_export_summary(problem, plan, cmd, args.out), file=report)
    if args.plot:
        from bat_opt.plotting import plot_commands

        save(plot_commands(problem, plan, cmd), args.plot)
    return EXIT_OK if cmd.ok else EXIT_INFEASIBLE


def _export_summary(problem, plan, cmd, out) -> str:
    lines = [f"export    {len(cmd.t)} rows at {cmd.rate:g} Hz" + (f" -> {out}" if out else ""),
             f"plan      {plan.planner}: hit at {plan.t_hit:.4f} s (file time {cmd.t_hit:.4f} s), "
             f"E = {plan.energy:.4f} J",
             f"swing     {cmd.generator}: starts at file time {cmd.swing_start - cmd.t0:.4f} s, "
             f"time-optimal {cmd.swing.time_optimal:.4f} s of a {cmd.swing.budget:.4f} s budget",
             f"after     joint rates {fmt_vec(cmd.velocity_after)} rad/s after the impact, at rest at file time "
             f"{cmd.brake_end - cmd.t0:.4f} s",
             f"torque    peak {np.max(np.abs(cmd.torque[:, 0])):.2f} / {problem.arm.torque[0]:g} N m (joint 2), "
             f"{np.max(np.abs(cmd.torque[:, 1])):.2f} / {problem.arm.torque[1]:g} N m (joint 4)",
             f"SPEED     peak bat-tip speed {cmd.peak_tip_speed:.2f} m/s, elbow {cmd.peak_elbow_speed:.2f} m/s "
             f"(the WAM safety module faults at 1.0 m/s by default)"]
    for name, (v, lim, ok) in cmd.checks.items():
        mark = {True: "ok", False: "FAILED", None: "reported"}[ok]
        lines.append(f"  {mark:<8} {name}: {v:.4g}" + (f" (limit {lim:g})" if lim else ""))
    lines += [f"note      {n}" for n in cmd.notes]
    lines.append("checks    " + ("all passed" if cmd.ok else "FAILED: " + ", ".join(cmd.failed())))
    return "\n".join(lines)

