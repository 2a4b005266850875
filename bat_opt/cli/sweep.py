"""``bat-opt sweep``: the closed loop's success rate over a grid of problem settings."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from bat_opt.cli.common import (EXIT_OK, MAX_THROWS, UsageError, apply_overrides, bounded_int,
                                check_distinct_outputs, check_loop_args, check_loop_hit_time, check_output_path,
                                check_plot_path, check_policy, given_overrides, loop_args, loop_settings,
                                overrides_line, overrides_of, planner_arg, planner_options, planning_args,
                                problem_arg, progress_arg, progress_of, save, say, scheduler_args, seed_arg, truth_arg,
                                write_file)
from bat_opt.plan import json_value
from bat_opt.planners import get_planner
from bat_opt.problem import DEFAULT_NAME, problem_data, problem_from_dict

NAME = "sweep"
HELP = "a parameter study: the closed loop's success rate over a grid of problem settings"


def add_arguments(p) -> None:
    """The options of ``bat-opt sweep``."""
    problem_arg(p)
    p.add_argument("--param", action="append", required=True, metavar="TABLE.KEY=VALUES",
                   help="a problem key and its values: START:STOP:COUNT or a comma-separated list "
                        "(e.g. task.restitution=0.4:1.0:7, model.impact=rigid,paper); repeat for a grid")
    p.add_argument("--throws", type=bounded_int("--throws", 1, MAX_THROWS), default=100, metavar="N",
                   help="hand throws per combination (the same throws for every combination)")
    seed_arg(p)
    loop_args(p, "closed-loop mode, as simulate's: plan-once, replan, or both (each combination under each mode on "
                 "the same throws; the rows' params then hold the mode)")
    truth_arg(p, "; sim.* and controller.* keys sweep the world's (refused under ideal, which has none)")
    planner_arg(p, "planner of each frame: one that can spread its scan over camera frames")
    planning_args(p)
    scheduler_args(p)
    progress_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", metavar="FILE", help="write one row per combination (a file, written atomically)")
    p.add_argument("--plot", metavar="FILE", help="success against each swept parameter, with 95 %% intervals")


def run(args) -> int:
    """Simulate every combination and print (or write) its success rate with its interval."""
    from bat_opt.analysis import sweep

    if args.json and args.csv:
        raise UsageError("--json and --csv: choose one")
    check_loop_args(args)
    csv_path = check_output_path("--csv", args.csv)
    check_plot_path(args.plot)
    check_distinct_outputs(("--csv", args.csv), ("--plot", args.plot), inputs=[args.problem])
    try:
        params = [sweep.parse_param(s) for s in args.param]
        sweep.combinations(params)
        sweep.check_truth(params, args.truth)
        from bat_opt.sim.worlds import world_source

        world = world_source(args.truth)   # before any work: an unreadable world file is one line
    except sweep.SweepError as e:
        raise UsageError(str(e)) from None
    data = problem_data(args.problem)
    name = DEFAULT_NAME if args.problem is None else Path(args.problem).stem
    data = _with_overrides(args, data, params, name)
    try:
        for combo in sweep.combinations(params):   # every combination validated before any work
            hit_time = sweep.problem_for(data, combo, name).task.hit_time   # (task.hit_time is not swept)
            sweep.world_for_combo(world, combo)
        check_loop_hit_time(args, hit_time, NAME)
        settings = loop_settings(args)
        modes = [S.mode for S in settings]
        rows = sweep.run(data, params, args.throws, args.seed, settings, scheduler=args.scheduler,
                         workers=args.workers, name=name, world=world, drop=args.drop,
                         progress=progress_of(args))
    except sweep.SweepError as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps(json_value({"problem": name, "seed": args.seed, "mode": args.mode, "planner": args.planner,
                                     **({"noiseless": True} if args.noiseless else {}),
                                     **({"drop": args.drop} if args.drop is not None else {}),
                                     **({"truth": args.truth} if args.truth != "ideal" else {}),
                                     **({"overrides": overrides_of(args)} if overrides_of(args) else {}),
                                     "throws": args.throws, "rows": rows}), indent=2))
    else:
        print(f"problem   {name}: {args.throws} throws per combination, seed {args.seed}, {' and '.join(modes)}, "
              f"planner {args.planner}" + (f", truth {args.truth}" if args.truth != "ideal" else "")
              + (" (noiseless)" if args.noiseless else ""))
        if overrides_line(args):
            print(overrides_line(args))
        from bat_opt.sim.closed_loop import planned_text, success_text

        for r in rows:   # success over the planned throws, the planned fraction beside it (simulate's)
            print(f"  {', '.join(f'{k}={v}' for k, v in r['params'].items()):<48} planned "
                  f"{planned_text(r['planned'], r['throws']):<18} success {success_text(r['success'], r['planned'])}")
    if csv_path is not None:
        buf = io.StringIO()
        names = list(rows[0]["params"]) if rows else [p.name for p in params]
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*names, "throws", "planned", "success", "success_rate", "ci95_low", "ci95_high"])
        for r in rows:
            w.writerow([*(r["params"][n] for n in names), r["throws"], r["planned"], r["success"],
                        *json_value([r["success_rate"], *r["ci95"]])])
        write_file("--csv", csv_path, buf.getvalue())
        say(args, f"rows      {args.csv}")
    if args.plot:
        from bat_opt.plotting.sweep import plot_sweep

        say(args, save(plot_sweep(rows, [p.name for p in params], series=("mode",) if len(modes) > 1 else ()),
                       args.plot))
    return EXIT_OK


def _with_overrides(args, data: dict, params, name: str) -> dict:
    """The problem's tables with the command line's planning flags written in, each validated
    against the problem first (the error names the flag); a flag on a key that a --param sweeps is
    refused (one of the two would be silently ignored)."""
    given = given_overrides(args)
    swept = {p.name for p in params}
    for (table, key), (flag, value) in given.items():
        if f"{table}.{key}" in swept:
            raise UsageError(f"{flag} {value}: --param {table}.{key} sweeps the same key; give one or the other")
    base = problem_from_dict(data, name=name)
    checked = apply_overrides(args, base)
    check_policy(args, checked.with_task(hit_time=None), get_planner(args.planner))
    planner_options(args, [args.planner])   # the loop's planners take none: a given one is refused
    from bat_opt.analysis.sweep import with_keys

    return with_keys(data, overrides_of(args))
