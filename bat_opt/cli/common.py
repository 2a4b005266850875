"""What every ``bat-opt`` subcommand shares: exit codes, argument groups, problem loading,
option validation through the problem schema, and plot files."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

from bat_opt.model.arm import ENERGY_MODELS
from bat_opt.model.impact import IMPACT_MODELS
from bat_opt.planners import planner_names
from bat_opt.problem import SWING_MODELS, ProblemError, default_problem, load_problem

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """A usage error of the command line: the message names the option, the value and what is allowed."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2, one line, no traceback
        self.print_usage(sys.stderr)
        print(f"bat-opt: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def problem_arg(p):
    p.add_argument("problem", nargs="?", metavar="PROBLEM.toml",
                   help="problem file (TOML); default: the built-in Figs. 5-6 ellipse throw")


def planner_name(value: str) -> str:
    """argparse type of --planner: a registered planner's name."""
    if value not in planner_names():
        raise argparse.ArgumentTypeError(f"unknown planner {value!r}; choose from {', '.join(planner_names())}")
    return value


def planner_arg(p):
    p.add_argument("--planner", default="discretised", metavar="NAME", type=planner_name,
                   help="planner: " + ", ".join(planner_names()) + " (default: discretised)")


def model_args(p):
    p.add_argument("--samples", type=int, metavar="N", help="contact samples per hit time")
    p.add_argument("--vertex-normals", type=int, metavar="N", help="polygon: normals per vertex")
    p.add_argument("--impact", choices=IMPACT_MODELS, help="impact model (overrides [model] impact)")
    p.add_argument("--energy", choices=ENERGY_MODELS, help="energy model (overrides [model] energy)")
    p.add_argument("--brake", action="store_true", default=None,
                   help="only hits after which the arm can brake to rest inside its joint ranges ([planner] brake)")
    p.add_argument("--swing-model", choices=SWING_MODELS,
                   help="(29) as printed ('paper') or with the jerk ramps ('jerk-limited'; overrides [model] swing)")


def load(args):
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
        problem = as_flag(lambda: problem.with_settings(**settings), "planner", settings)
    if args.impact or args.energy or args.swing_model:
        problem = replace(problem, model=replace(problem.model, impact=args.impact or problem.model.impact,
                                                 energy=args.energy or problem.model.energy,
                                                 swing=args.swing_model or problem.model.swing))
    return problem


def as_flag(build, table, values, flags=None):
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


def check_plot_path(path):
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


def save(fig, path):
    try:
        fig.savefig(path, dpi=130, bbox_inches="tight")
    except OSError as e:
        raise UsageError(f"--plot {path}: cannot write ({e.strerror})") from None


def fmt_vec(v, nd=3):
    return "(" + ", ".join("nan" if not math.isfinite(x) else f"{x:.{nd}f}" for x in v) + ")"
