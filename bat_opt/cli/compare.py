"""``bat-opt compare``: planners side by side on problems and seeded random throws."""

from __future__ import annotations

import csv
import io
import json
import sys

import numpy as np

from bat_opt.cli.common import (EXIT_INTERRUPTED, EXIT_OK, MAX_RANDOM, UsageError, apply_overrides, as_flag,
                                bounded_int, check_distinct_outputs, check_output_path, check_plot_path,
                                check_policy_hit_time, check_workers, given_overrides, interrupted_line,
                                nothing_to_scan, overrides_line, overrides_of, planner_options, planning_args,
                                progress_arg, progress_of, save, say, scan_asked, scheduler_args, seed_arg,
                                write_file)
from bat_opt.planners import get_planner, planner_names
from bat_opt.problem import load_problem

NAME = "compare"
HELP = "run planners side by side on problems and random throws"


from bat_opt.analysis.random_problems import LATEST, VERSIONS


def add_arguments(p) -> None:
    """The options of ``bat-opt compare``."""
    p.add_argument("problems", nargs="*", metavar="PROBLEM.toml", help="problem files (none: only --random)")
    p.add_argument("--random", type=bounded_int("--random", 0, MAX_RANDOM), default=0, metavar="N",
                   help=f"add N seeded random throws through reach (N <= {MAX_RANDOM})")
    p.add_argument("--random-version", type=int, choices=sorted(VERSIONS), default=LATEST, metavar="V",
                   help=f"the random generator's version: {LATEST} draws every built-in shape, 1 the ellipse, circle "
                        f"and hexagon only (the draws of the measurements up to 2026-12-15); a seed and a version "
                        f"name the same throws for good")
    seed_arg(p)
    p.add_argument("--planners", default="discretised,nlp", metavar="LIST",
                   help="comma-separated: " + ", ".join(planner_names()))
    planning_args(p)
    scheduler_args(p)
    progress_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (rows and summary)")
    p.add_argument("--csv", metavar="FILE", help="write one row per problem and planner (a file, written atomically)")
    p.add_argument("--plot", metavar="FILE", help="draw Fig. 6a for the first problem: feasible region and optima")


def run(args) -> int:
    """Run the planners on the problems and print (or write) the comparison."""
    from bat_opt.analysis import compare
    from bat_opt.analysis.random_problems import random_problems

    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in planner_names()]
    if bad or not planners:
        raise UsageError(f"--planners {args.planners}: unknown {', '.join(bad) or 'empty list'}; "
                         f"choose from {', '.join(planner_names())}")
    options = planner_options(args, planners, "--planners")
    if args.seed and not args.random:   # (0 is also the default: a given --seed 0 cannot be told apart)
        raise UsageError(f"--seed {args.seed}: applies to --random only (it draws the random throws; the problem "
                         f"files are not random)")
    if args.random_version != LATEST and not args.random:
        raise UsageError(f"--random-version {args.random_version}: applies to --random only (it chooses the generator "
                         f"of the random throws)")
    if args.json and args.csv:
        raise UsageError("--json and --csv: choose one")
    check_workers(args)
    csv_path = check_output_path("--csv", args.csv)
    check_plot_path(args.plot)
    check_distinct_outputs(("--csv", args.csv), ("--plot", args.plot), inputs=args.problems)
    problems = [load_problem(p) for p in args.problems] + random_problems(args.random, args.seed, version=args.random_version)
    if not problems:
        raise UsageError("no problems: give PROBLEM.toml files or --random N")
    problems = _with_flags(args, problems, planners)
    from bat_opt.parallel import Interrupted

    try:
        rows, plans = compare.run(problems, planners, starts=options.get("starts", "branches"), solver=options.get("solver"),
                                  scheduler=args.scheduler, workers=args.workers, progress=progress_of(args))
        stopped = None
    except Interrupted as e:   # Ctrl-C: the summary of the problems done, and no files
        rows, plans = compare.merge(r for r, done in zip(e.results, e.finished) if done)
        stopped = e
    summary = compare.summarize(rows, planners)
    if args.json:
        done = stopped.done if stopped is not None else len(problems)
        print(json.dumps({"rows": compare.rows_as_dicts(rows), "summary": summary, "interrupted": stopped is not None,
                          "problems_done": done, "problems_total": len(problems),
                          **({"overrides": overrides_of(args)} if overrides_of(args) else {})}, indent=2))
    else:
        if stopped is not None:
            print(f"INTERRUPTED (Ctrl-C) after {stopped.done} of {stopped.total} problems: the summary counts the "
                  f"problems done")
        if overrides_line(args):
            print(overrides_line(args))
        print(compare.format_summary(summary))
    if stopped is not None:
        print(interrupted_line(stopped, "problems", (args.csv, args.plot)), file=sys.stderr)
        return EXIT_INTERRUPTED
    if csv_path is not None:
        buf = io.StringIO()
        dicts = compare.rows_as_dicts(rows)
        w = csv.DictWriter(buf, fieldnames=list(dicts[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(dicts)
        write_file("--csv", csv_path, buf.getvalue())
        print(f"rows      {args.csv}")
    if args.plot:
        from bat_opt.plotting import plot_region

        first = problems[0]
        name = first.name or "problem"
        shown = [pl for (pn, _), pl in plans.items() if pn == name and pl.ok]
        t = plans[(name, "discretised")].t_hit
        t = t if np.isfinite(t) else (first.task.hit_time or 0.39)
        say(args, save(plot_region(first, t, plans=shown), args.plot))
    return EXIT_OK



def _with_flags(args, problems, planners):
    """Every problem with the planning flags applied: the problem keys (a sampling flag applies to
    the problems whose shape it sets, and must apply to one), and --hit-time: T fixes every
    problem's hit time (refused with a planner that chooses the hit time itself), scan drops the
    files' hit times (and some file must set one)."""
    for (_, key), (flag, value) in given_overrides(args).items():
        if key in ("samples", "vertex_normals") and all(P.object.shape.sampling != key for P in problems):
            raise UsageError(f"{flag} {value}: applies to none of the problems, whose shapes' contacts are set by "
                             + " and ".join(sorted({'--' + P.object.shape.sampling.replace('_', '-') for P in problems})))
    problems = [apply_overrides(args, P, strict=False) for P in problems]
    if scan_asked(args):
        if all(P.task.hit_time is None for P in problems):
            raise nothing_to_scan(args, "every problem")
        return [P.with_task(hit_time=None) for P in problems]
    if args.hit_time is not None:
        choosers = [n for n in planners if "hit_time" not in get_planner(n).Options.__dataclass_fields__]
        if choosers:
            raise UsageError(f"--hit-time {args.hit_time:g}: does not apply to --planners {', '.join(choosers)}, which "
                             f"choose the hit time themselves")
        check_policy_hit_time(args)
        t = args.hit_time
        return [as_flag(lambda: P.with_task(hit_time=t), "task", {"hit_time": t}) for P in problems]
    return problems
