"""The ``bat-opt`` command line.

Exit codes: 0 a plan was found, 1 no feasible hit (with the reason), 2 invalid input or usage.
User errors print one line naming the key, the value and what is allowed; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from bat_opt import __version__
from bat_opt.planners import PlannerError, get_planner, make_options, planner_names
from bat_opt.trajectory import GENERATORS
from bat_opt.trajectory.export import FORMATS
from bat_opt.problem import POLICIES, SWING_MODELS, ProblemError, default_problem, load_problem
from bat_opt.model.arm import ENERGY_MODELS
from bat_opt.model.impact import IMPACT_MODELS

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2, one line, no traceback
        self.print_usage(sys.stderr)
        print(f"bat-opt: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _problem_arg(p):
    p.add_argument("problem", nargs="?", metavar="PROBLEM.toml",
                   help="problem file (TOML); default: the built-in Figs. 5-6 ellipse throw")


def _planner_name(value: str) -> str:
    """argparse type of --planner: a registered planner's name."""
    if value not in planner_names():
        raise argparse.ArgumentTypeError(f"unknown planner {value!r}; choose from {', '.join(planner_names())}")
    return value


def _planner_arg(p):
    p.add_argument("--planner", default="discretised", metavar="NAME", type=_planner_name,
                   help="planner: " + ", ".join(planner_names()) + " (default: discretised)")


def _model_args(p):
    p.add_argument("--samples", type=int, metavar="N", help="contact samples per hit time")
    p.add_argument("--vertex-normals", type=int, metavar="N", help="polygon: normals per vertex")
    p.add_argument("--impact", choices=IMPACT_MODELS, help="impact model (overrides [model] impact)")
    p.add_argument("--energy", choices=ENERGY_MODELS, help="energy model (overrides [model] energy)")
    p.add_argument("--brake", action="store_true", default=None,
                   help="only hits after which the arm can brake to rest inside its joint ranges ([planner] brake)")
    p.add_argument("--swing-model", choices=SWING_MODELS,
                   help="(29) as printed ('paper') or with the jerk ramps ('jerk-limited'; overrides [model] swing)")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="bat-opt", description="Plan how a 2-DOF arm bats a flying 2D object to a target.")
    ap.add_argument("--version", action="version", version=f"bat-opt {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("solve", help="plan one hit and re-simulate it")
    _problem_arg(s)
    _planner_arg(s)
    s.add_argument("--hit-time", type=float, metavar="T", help="plan for this hit time [s] (default: scan)")
    s.add_argument("--policy", choices=POLICIES, help="scan policy (default: the problem's, 'earliest')")
    _model_args(s)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--plot", metavar="FILE", help="draw the batting configuration (Figs. 6b, 7)")

    q = sub.add_parser("poses", help="list the feasible poses at a hit time (Fig. 5)")
    _problem_arg(q)
    q.add_argument("--time", type=float, required=True, metavar="T", help="hit time [s]")
    _model_args(q)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--plot", metavar="FILE", help="draw the Fig. 5-style feasible poses over a range of times")
    q.add_argument("--plot-times", type=float, nargs=3, metavar=("START", "END", "COUNT"),
                   help="times drawn by --plot (default: 12 times across the reach window)")
    c = sub.add_parser("compare", help="run planners side by side on problems and random throws")
    c.add_argument("problems", nargs="*", metavar="PROBLEM.toml", help="problem files (none: only --random)")
    c.add_argument("--random", type=int, default=0, metavar="N", help="add N seeded random throws through reach")
    c.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random throws")
    c.add_argument("--planners", default="discretised,nlp", metavar="LIST",
                   help="comma-separated: " + ", ".join(planner_names()))
    c.add_argument("--starts", default="branches",
                   help="multi-start strategy of the planners that take one (the NLPs: best, branches, all)")
    c.add_argument("--json", action="store_true", help="print one JSON object (rows and summary)")
    c.add_argument("--csv", metavar="FILE", help="write one row per problem and planner")
    c.add_argument("--plot", metavar="FILE", help="draw Fig. 6a for the first problem: feasible region and optima")
    e = sub.add_parser("export", help="turn a plan into WAM joint commands (rest, swing, hit, follow-through)")
    _problem_arg(e)
    _planner_arg(e)
    e.add_argument("--hit-time", type=float, metavar="T", help="plan for this hit time [s] (default: scan)")
    e.add_argument("--generator", default="ruckig", choices=tuple(GENERATORS),
                   help="swing generator (default ruckig: jerk-limited)")
    e.add_argument("--format", choices=FORMATS, help="default: from --out's extension, else csv")
    e.add_argument("--rate", type=float, metavar="HZ", help="control rate (default: [wam] rate, 500 Hz)")
    e.add_argument("--out", metavar="FILE", help="output file (default: standard output; npz needs a file)")
    e.add_argument("--plot", metavar="FILE", help="draw positions, velocities, accelerations and torques")
    _model_args(e)

    m = sub.add_parser("simulate", help="closed-loop batting: camera, Kalman filter, Algorithm 1 (Table II)")
    _problem_arg(m)
    m.add_argument("--throws", type=int, default=100, metavar="N", help="hand throws around the problem's throw")
    m.add_argument("--seed", type=int, default=0, metavar="S")
    _planner_arg(m)
    m.add_argument("--mode", default="both", choices=("plan-once", "replan", "both"))
    m.add_argument("--jobs", type=int, default=1, metavar="J", help="processes")
    m.add_argument("--noiseless", action="store_true", help="no camera or actuation noise")
    m.add_argument("--drop", type=float, default=0.0, metavar="P", help="probability that a camera frame is dropped")
    m.add_argument("--json", action="store_true", help="print one JSON object")
    m.add_argument("--plot", metavar="FILE", help="target-error histograms per mode and one throw's flight")
    return ap


def _load(args):
    problem = load_problem(args.problem) if args.problem else default_problem()
    settings = {}
    if args.samples is not None:
        settings["samples"] = args.samples
    if args.vertex_normals is not None:
        settings["vertex_normals"] = args.vertex_normals
    if getattr(args, "policy", None):
        settings["policy"] = args.policy
    if args.brake:
        settings["brake"] = True
    if settings:
        problem = _as_flag(lambda: problem.with_settings(**settings), "planner", settings)
    if args.impact or args.energy or args.swing_model:
        from dataclasses import replace

        problem = replace(problem, model=replace(problem.model, impact=args.impact or problem.model.impact,
                                                 energy=args.energy or problem.model.energy,
                                                 swing=args.swing_model or problem.model.swing))
    return problem


def _as_flag(build, table, values, flags=None):
    """Validate CLI values through the problem schema, naming the flag the user typed."""
    try:
        return build()
    except ProblemError as e:
        msg = str(e)
        for key, value in values.items():
            if msg.startswith(f"{table}.{key} ") and ": " in msg:
                flag = (flags or {}).get(key, "--" + key.replace("_", "-"))
                raise ProblemError(f"{flag} {value} ({table}.{key}): {msg.split(': ', 1)[1]}") from None
        raise


def _check_plot_path(path):
    if path is None:
        return
    p = Path(path)
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fmts = Figure().canvas.get_supported_filetypes()
    ext = p.suffix.lstrip(".").lower()
    if ext not in fmts:
        raise UsageError(f"--plot {path}: unknown image format {ext!r}; use one of {', '.join(sorted(fmts))}")
    if not p.parent.exists():
        raise UsageError(f"--plot {path}: directory {str(p.parent)!r} does not exist")


def _save(fig, path):
    try:
        fig.savefig(path, dpi=130, bbox_inches="tight")
    except OSError as e:
        raise UsageError(f"--plot {path}: cannot write ({e.strerror})") from None


def _fmt_vec(v, nd=3):
    return "(" + ", ".join("nan" if not math.isfinite(x) else f"{x:.{nd}f}" for x in v) + ")"


def _human(problem, plan) -> str:
    lines = [f"problem   {problem.name}", f"planner   {plan.planner} (impact model {plan.impact_model}, "
             f"energy model {plan.energy_model})"]
    if plan.ok:
        how = (f"Ipopt {plan.solver_status}, {plan.iterations} iterations, best of {plan.starts} start(s)"
               if plan.solver_status else
               f"{plan.hit_times_scanned} hit time(s) scanned, {plan.feasible_states} feasible state(s) at t_hit")
        lines += [
            f"hit       t = {plan.t_hit:.4f} s ({how})",
            f"arm       theta = {_fmt_vec(plan.theta)} rad, theta_dot = {_fmt_vec(plan.theta_dot)} rad/s",
            f"swing     tau = {plan.tau:.4f} s, tau1 = {plan.tau1:.4f} s, tau2 = {plan.tau2:.4f} s "
            f"(start at t = {plan.t_hit - plan.tau:.4f} s)",
            f"energy    E = {plan.energy:.4f} J",
            f"contact   p = {_fmt_vec(plan.contact_point)} m, n = {_fmt_vec(plan.contact_normal)}, "
            f"v_bn = {plan.v_bn:.4f} m/s",
            f"object    V+ = {_fmt_vec(plan.object_velocity_after)} m/s, "
            f"omega+ = {plan.object_angular_velocity_after:.3f} rad/s",
            f"check     re-simulated: closest approach {plan.target_error * 1e3:.3g} mm from the target "
            f"{_fmt_vec(problem.task.target)} after {plan.flight_time:.4f} s",
            f"time      {plan.solve_time_s * 1e3:.2f} ms",
        ]
    else:
        lines += [f"status    no feasible hit ({plan.status.value})", f"reason    {plan.reason}"]
        if plan.violations:
            lines += [f"violated  {k}: {v:.3g}" for k, v in plan.violations.items()]
    return "\n".join(lines)


def cmd_solve(args) -> int:
    problem = _load(args)
    if args.hit_time is not None:
        problem = _as_flag(lambda: problem.with_task(hit_time=args.hit_time), "task", {"hit_time": args.hit_time})
    _check_plot_path(args.plot)
    from bat_opt import solve

    plan = solve(problem, args.planner)
    if args.json:
        d = {"problem": problem.name, **plan.to_dict()}
        print(json.dumps(d, indent=2))
    else:
        print(_human(problem, plan))
    if args.plot:
        from bat_opt.plotting import plot_batting

        _save(plot_batting(problem, plan), args.plot)
        if not args.json:
            print(f"plot      {args.plot}")
    return EXIT_OK if plan.ok else EXIT_INFEASIBLE


def cmd_poses(args) -> int:
    problem = _load(args)
    _as_flag(lambda: problem.with_task(hit_time=args.time), "task", {"hit_time": args.time}, {"hit_time": "--time"})  # > tau_p
    _check_plot_path(args.plot)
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
    if args.json:
        print(json.dumps({"problem": problem.name, "time": args.time,
                          "object": {"position": [x, y], "angle": phi},
                          "swing_branch": swing_branch, "poses": poses,
                          "eliminated": {k: int(np.sum(v)) for k, v in st.removed.items()}}, indent=2))
    else:
        print(f"problem   {problem.name}")
        print(f"time      t = {args.time} s: object at ({x:.3f}, {y:.3f}) m, rotation {phi:.3f} rad")
        print(f"poses     {len(poses)} feasible pose(s) ((16)-(19), (13), (14), joint ranges); "
              f"the swing runs in the {swing_branch} Theta_2 branch")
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
            if not (n >= 1 and n == int(n) and t1 >= t0):
                raise UsageError(f"--plot-times {t0} {t1} {n}: need START <= END and a whole COUNT >= 1")
            times = np.linspace(t0, t1, int(n))
        else:
            times, window = scan_times(problem)
            times = np.linspace(times[0], times[-1], 12) if len(times) else np.array([args.time])
        _save(plot_poses(problem, times), args.plot)
    return EXIT_OK if poses else EXIT_INFEASIBLE


def cmd_compare(args) -> int:
    from bat_opt.analysis import compare
    from bat_opt.analysis.random_problems import random_problems

    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in planner_names()]
    if bad or not planners:
        raise UsageError(f"--planners {args.planners}: unknown {', '.join(bad) or 'empty list'}; "
                         f"choose from {', '.join(planner_names())}")
    for name in planners:  # the options are the planners' to validate
        p = get_planner(name)
        if "starts" in p.Options.__dataclass_fields__:
            make_options(p, starts=args.starts)
    if args.random < 0:
        raise UsageError(f"--random {args.random}: must be >= 0")
    if args.json and args.csv:
        raise UsageError("--json and --csv: choose one")
    problems = [load_problem(p) for p in args.problems] + random_problems(args.random, args.seed)
    if not problems:
        raise UsageError("no problems: give PROBLEM.toml files or --random N")
    _check_plot_path(args.plot)
    if args.csv and not Path(args.csv).resolve().parent.exists():
        raise UsageError(f"--csv {args.csv}: directory does not exist")
    rows, plans = compare.run(problems, planners, starts=args.starts)
    summary = compare.summarize(rows, planners)
    if args.json:
        print(json.dumps({"rows": compare.rows_as_dicts(rows), "summary": summary}, indent=2))
    else:
        print(compare.format_summary(summary))
    if args.csv:
        import csv

        dicts = compare.rows_as_dicts(rows)
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(dicts[0]))
            w.writeheader()
            w.writerows(dicts)
        print(f"rows      {args.csv}")
    if args.plot:
        from bat_opt.plotting import plot_region

        first = problems[0]
        name = first.name or "problem"
        shown = [pl for (pn, _), pl in plans.items() if pn == name and pl.ok]
        t = plans[(name, "discretised")].t_hit
        t = t if np.isfinite(t) else (first.task.hit_time or 0.39)
        _save(plot_region(first, t, plans=shown), args.plot)
    return EXIT_OK


def cmd_export(args) -> int:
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
    problem = _load(args)
    if args.hit_time is not None:
        problem = _as_flag(lambda: problem.with_task(hit_time=args.hit_time), "task", {"hit_time": args.hit_time})
    _check_plot_path(args.plot)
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

        _save(plot_commands(problem, plan, cmd), args.plot)
    return EXIT_OK if cmd.ok else EXIT_INFEASIBLE


def _export_summary(problem, plan, cmd, out) -> str:
    lines = [f"export    {len(cmd.t)} rows at {cmd.rate:g} Hz" + (f" -> {out}" if out else ""),
             f"plan      {plan.planner}: hit at {plan.t_hit:.4f} s (file time {cmd.t_hit:.4f} s), "
             f"E = {plan.energy:.4f} J",
             f"swing     {cmd.generator}: starts at file time {cmd.swing_start - cmd.t0:.4f} s, "
             f"time-optimal {cmd.swing.time_optimal:.4f} s of a {cmd.swing.budget:.4f} s budget",
             f"after     joint rates {_fmt_vec(cmd.velocity_after)} rad/s after the impact, at rest at file time "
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


def cmd_simulate(args) -> int:
    from bat_opt.sim.closed_loop import LoopSettings, format_summary, simulate, summarize

    if args.throws < 1:
        raise UsageError(f"--throws {args.throws}: must be >= 1")
    if not 1 <= args.jobs <= 64:
        raise UsageError(f"--jobs {args.jobs}: must be in [1, 64]")
    if not 0.0 <= args.drop < 1.0:
        raise UsageError(f"--drop {args.drop}: must be in [0, 1)")
    closed_loop_planners = [n for n in planner_names() if get_planner(n).incremental_scan]
    if args.planner not in closed_loop_planners:
        raise UsageError(f"--planner {args.planner}: the closed loop plans with one of "
                         f"{', '.join(closed_loop_planners)} (a planner that can spread its scan over camera frames)")
    _check_plot_path(args.plot)
    problem = load_problem(args.problem) if args.problem else default_problem()
    if problem.task.hit_time is not None:
        from dataclasses import replace

        problem = replace(problem, task=replace(problem.task, hit_time=None))  # the loop chooses
    modes = ("plan-once", "replan") if args.mode == "both" else (args.mode,)
    summaries, results = [], {}
    for mode in modes:
        settings = (LoopSettings.noiseless if args.noiseless else LoopSettings)(mode=mode, planner=args.planner)
        if args.drop:
            from dataclasses import replace as _r

            settings = _r(settings, camera=_r(settings.camera, drop_probability=args.drop))
        out, hand = simulate(problem, args.throws, args.seed, settings, jobs=args.jobs)
        results[mode] = out
        summaries.append(summarize(out, f"{args.planner}, {mode}"))
    key = {"circle": "ping-pong ball", "polygon": "cork hexagon"}.get(problem.object.shape.kind)
    if args.json:
        from bat_opt.sim.closed_loop import PAPER_TABLE_II

        print(json.dumps({"problem": problem.name, "seed": args.seed, "summaries": summaries,
                          "paper_table_ii": PAPER_TABLE_II.get(key)}, indent=2, default=float))
    else:
        print(f"problem   {problem.name}: {args.throws} throws, seed {args.seed}, planner {args.planner}"
              + (" (noiseless)" if args.noiseless else ""))
        print(format_summary(summaries, key))
    if args.plot:
        from bat_opt.plotting import plot_simulation

        _save(plot_simulation(problem, results, hand), args.plot)
    return EXIT_OK


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return {"solve": cmd_solve, "poses": cmd_poses, "compare": cmd_compare, "export": cmd_export,
                "simulate": cmd_simulate}[args.command](args)
    except (ProblemError, PlannerError, UsageError) as e:
        print(f"bat-opt: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        sys.stderr = open(os.devnull, "w")
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
