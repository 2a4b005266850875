"""``bat-opt compare``: planners side by side on problems and seeded random throws."""

from __future__ import annotations

import csv
import io
import json
import sys

import numpy as np

from bat_opt.cli.common import (EXIT_INTERRUPTED, EXIT_OK, MAX_RANDOM, UsageError, as_flag, bounded_int,
                                check_distinct_outputs, check_output_path, check_plot_path, check_solver,
                                check_workers, interrupted_line, progress_arg, progress_of, save, say, scheduler_args,
                                seed_arg, solver_arg, write_file)
from bat_opt.planners import get_planner, make_options, planner_names
from bat_opt.problem import check_friction, load_problem

NAME = "compare"
HELP = "run planners side by side on problems and random throws"


def add_arguments(p) -> None:
    """The options of ``bat-opt compare``."""
    p.add_argument("problems", nargs="*", metavar="PROBLEM.toml", help="problem files (none: only --random)")
    p.add_argument("--random", type=bounded_int("--random", 0, MAX_RANDOM), default=0, metavar="N",
                   help=f"add N seeded random throws through reach (N <= {MAX_RANDOM})")
    seed_arg(p)
    p.add_argument("--planners", default="discretised,nlp", metavar="LIST",
                   help="comma-separated: " + ", ".join(planner_names()))
    p.add_argument("--starts", metavar="STRATEGY",
                   help="multi-start strategy of the planners that take one (the NLPs: best, branches, all; "
                        "default: branches)")
    p.add_argument("--friction", type=float, metavar="MU",
                   help="Coulomb coefficient between bat and object for every problem (overrides [task] friction)")
    solver_arg(p)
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
    takes_starts = [n for n in planners if "starts" in get_planner(n).Options.__dataclass_fields__]
    if args.starts is not None and not takes_starts:
        raise UsageError(f"--starts {args.starts}: does not apply to --planners {', '.join(planners)}, which take no "
                         f"multi-start strategy (the NLPs do)")
    for name in takes_starts:  # the options are the planners' to validate
        make_options(get_planner(name), starts=args.starts or "branches")
    check_solver(args, planners)
    if args.seed and not args.random:   # (0 is also the default: a given --seed 0 cannot be told apart)
        raise UsageError(f"--seed {args.seed}: applies to --random only (it draws the random throws; the problem "
                         f"files are not random)")
    if args.json and args.csv:
        raise UsageError("--json and --csv: choose one")
    check_workers(args)
    csv_path = check_output_path("--csv", args.csv)
    check_plot_path(args.plot)
    check_distinct_outputs(("--csv", args.csv), ("--plot", args.plot), inputs=args.problems)
    problems = [load_problem(p) for p in args.problems] + random_problems(args.random, args.seed)
    if not problems:
        raise UsageError("no problems: give PROBLEM.toml files or --random N")
    if args.friction is not None:
        mu = args.friction
        problems = [as_flag(lambda: check_friction(p.with_task(friction=mu)), "task", {"friction": mu}) for p in problems]
    from bat_opt.parallel import Interrupted

    try:
        rows, plans = compare.run(problems, planners, starts=args.starts or "branches", solver=args.solver,
                                  scheduler=args.scheduler, workers=args.workers, progress=progress_of(args))
        stopped = None
    except Interrupted as e:   # Ctrl-C: the summary of the problems done, and no files
        rows, plans = compare.merge(r for r, done in zip(e.results, e.finished) if done)
        stopped = e
    summary = compare.summarize(rows, planners)
    if args.json:
        done = stopped.done if stopped is not None else len(problems)
        print(json.dumps({"rows": compare.rows_as_dicts(rows), "summary": summary, "interrupted": stopped is not None,
                          "problems_done": done, "problems_total": len(problems)}, indent=2))
    else:
        if stopped is not None:
            print(f"INTERRUPTED (Ctrl-C) after {stopped.done} of {stopped.total} problems: the summary counts the "
                  f"problems done")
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

