"""``bat-opt export``: a plan as WAM joint commands (rest, swing, hit, follow-through)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from dataclasses import replace

from bat_opt import solve
from bat_opt.cli.common import (EXIT_INFEASIBLE, EXIT_OK, UsageError, check_distinct_outputs, check_output_path,
                                check_parent, check_plot_path, fmt_vec, load_for_planner, planner_arg, planning_args,
                                problem_arg, save, say, write_file)
from bat_opt.trajectory import GENERATORS
from bat_opt.trajectory.base import FOLLOWS
from bat_opt.trajectory.commands import build_commands
from bat_opt.trajectory.export import DIRECTORY_FORMATS, FORMATS, render

NAME = "export"
HELP = "turn a plan into WAM joint commands (rest, swing, hit, follow-through)"


def add_arguments(p) -> None:
    """The options of ``bat-opt export``."""
    problem_arg(p)
    planner_arg(p)
    p.add_argument("--generator", default="ruckig", choices=tuple(GENERATORS),
                   help="swing generator: ruckig (jerk-limited; plans with --swing-model jerk-limited unless one is "
                        "chosen), paper (the profile of (27)), toppra (time-optimal under torque limits)")
    p.add_argument("--format", choices=FORMATS, help="file format (default: from --out's extension, else csv); "
                                                     "rosbag2: a ROS 2 bag (MCAP), a directory")
    p.add_argument("--rate", type=float, metavar="HZ", help="control rate (default: [wam] rate, 500 Hz)")
    p.add_argument("--out", metavar="FILE", help="output file, written atomically (default: standard output; npz "
                                                  "needs a file); for rosbag2 a new directory (must not exist)")
    p.add_argument("--plot", metavar="FILE", help="draw positions, velocities, accelerations and torques")
    planning_args(p)


def run(args) -> int:
    """Plan a hit and write its WAM commands (to --out, atomically, or to standard output)."""
    fmt = args.format
    directory = (fmt or (Path(args.out).suffix.lstrip(".").lower() if args.out else "")) in DIRECTORY_FORMATS
    out = check_bag_path("--out", args.out) if directory else check_output_path("--out", args.out)
    ext = out.suffix.lstrip(".").lower() if out is not None else ""
    if out is not None and fmt is None:
        if ext not in FORMATS:
            raise UsageError(f"--out {args.out}: cannot tell the format from {ext or '(no extension)'!r}; give "
                             f"--format {'|'.join(FORMATS)}")
        fmt = ext
    elif ext in FORMATS and ext != fmt:
        # the extension names a format: a file that says json and holds CSV is read wrongly later
        name = ("a directory name without a file format's extension" if fmt in DIRECTORY_FORMATS else
                f"a file name ending in .{fmt}")
        raise UsageError(f"--out {args.out}: its extension says {ext}, but --format is {fmt}; give {name}, or leave "
                         f"--format out (it is taken from the extension)")
    fmt = fmt or "csv"
    if fmt == "npz" and out is None:
        raise UsageError("--format npz: needs --out FILE (binary)")
    if fmt in DIRECTORY_FORMATS and out is None:
        raise UsageError(f"--format {fmt}: needs --out DIR (a ROS 2 bag is a directory)")
    if args.rate is not None and not 10 <= args.rate <= 10_000:
        raise UsageError(f"--rate {args.rate}: must be in [10, 10000] Hz")
    problem, options = load_for_planner(args)
    check_plot_path(args.plot)
    check_distinct_outputs(("--out", args.out), ("--plot", args.plot), inputs=[args.problem])
    # a generator that follows only one swing model (Ruckig: the jerk-limited (29)) gets plans made
    # for it, unless the user chose the model explicitly (on the command line or in the file)
    needed = FOLLOWS.get(args.generator)
    chosen = args.swing_model or ("model.swing" in problem.given and problem.model.swing)
    note = ""
    if needed and not chosen and problem.model.swing != needed:
        problem = replace(problem, model=replace(problem.model, swing=needed))
        note = f"planned with --swing-model {needed}: the {args.generator} swing follows only that model of (29)"
    plan = solve(problem, args.planner, **options)
    if not plan.ok:
        print(f"bat-opt: no plan to export ({plan.status.value}): {plan.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    cmd = build_commands(problem, plan, args.generator, rate=args.rate)
    if not cmd.made:
        print(f"bat-opt: no {args.generator} swing for the plan: {cmd.reason}", file=sys.stderr)
        return EXIT_INFEASIBLE
    if fmt in DIRECTORY_FORMATS:
        _write_bag(out, problem, plan, cmd)
    else:
        content = render(problem, plan, cmd, fmt)
        if out is not None:
            write_file("--out", out, content)
        else:
            sys.stdout.write(content)
    summary = _export_summary(problem, plan, cmd, args.out)
    if fmt in DIRECTORY_FORMATS:
        summary += "\n" + _bag_summary(cmd)
    print(summary + (f"\nnote      {note}" if note else ""), file=sys.stdout if out is not None else sys.stderr)
    if args.plot:
        from bat_opt.plotting import plot_commands

        say(args, save(plot_commands(problem, plan, cmd), args.plot))
    return EXIT_OK if cmd.ok else EXIT_INFEASIBLE


def check_bag_path(flag: str, path) -> Path | None:
    """Before any work: ``path`` names a new directory (it must not exist; a bag is never written
    over an old one) in an existing, writable directory. Returns it as a Path (None stays None)."""
    if path is None:
        return None
    if str(path) == "-":
        raise UsageError(f"{flag} -: give a directory name (a ROS 2 bag is a directory, not standard output)")
    p = Path(path)
    if p.exists() or p.is_symlink():
        raise UsageError(f"{flag} {path}: exists already; a ROS 2 bag is written as a new directory (remove it or "
                         f"give another name)")
    return check_parent(flag, p)


def _write_bag(out, problem, plan, cmd) -> None:
    """The bag at ``out`` (bat_opt.trajectory.rosbag.write_bag: a temporary directory renamed into
    place); a failed write leaves no directory and is a one-line UsageError."""
    from bat_opt.trajectory.rosbag import write_bag     # first: a missing rosbags is one line (bat_opt.extras)

    from rosbags.rosbag2 import WriterError

    try:
        write_bag(out, problem, plan, cmd)
    except OSError as e:
        raise UsageError(f"--out {out}: cannot write ({e.strerror or e})") from None
    except WriterError as e:
        raise UsageError(f"--out {out}: cannot write ({e})") from None


def _bag_summary(cmd) -> str:
    from bat_opt.trajectory.rosbag import EPOCH_NS

    return (f"bag       ROS 2 bag (MCAP): /joint_command {len(cmd.t)} JointState at {cmd.rate:g} Hz (stamp = "
            f"{EPOCH_NS * 1e-9:g} s + file time), /joint_trajectory 1 JointTrajectory, /bat_opt/plan 1 String")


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

