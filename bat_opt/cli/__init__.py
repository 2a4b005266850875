"""The ``bat-opt`` command line: one module per subcommand, and ``common`` for what they share.

Exit codes: 0 a plan was found, 1 no feasible hit (with the reason), 2 invalid input or usage.
User errors print one line naming the key, the value and what is allowed; never a traceback.
"""

from __future__ import annotations

import os
import sys
import warnings

import numpy as np

from bat_opt import __version__
from bat_opt.cli import compare, export, poses, simulate, solve, sweep
from bat_opt.cli.common import EXIT_OK, EXIT_USAGE, Parser, UsageError
from bat_opt.extras import MissingExtra
from bat_opt.parallel import SchedulerError
from bat_opt.planners import PlannerError
from bat_opt.problem import ProblemError

#: the subcommands, in the order --help lists them
COMMANDS = (solve, poses, compare, export, simulate, sweep)


def build_parser() -> Parser:
    """The argument parser of every subcommand."""
    ap = Parser(prog="bat-opt", description="Plan how a 2-DOF arm bats a flying 2D object to a target.")
    ap.add_argument("--version", action="version", version=f"bat-opt {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_arguments(sub.add_parser(command.NAME, help=command.HELP))
    return ap


def main(argv=None) -> int:
    """Run ``bat-opt ARGV``; returns the exit code (0, 1 or 2, see the module docstring)."""
    args = build_parser().parse_args(argv)
    run = {command.NAME: command.run for command in COMMANDS}[args.command]
    try:
        # numpy's floating-point warnings are not the user's business: inputs are bounded by the
        # schema, and a result that overflows is reported by the checks, not by a warning
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            code = run(args)
            sys.stdout.flush()
        return code
    except (ProblemError, PlannerError, UsageError, MissingExtra) as e:
        print(f"bat-opt: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except SchedulerError as e:
        print(f"bat-opt: error: --scheduler {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        _silence_stdout()
        return EXIT_OK
    except OSError as e:
        if e.filename is not None:
            raise
        # standard output could not be written (a full disk): say so in one line
        _silence_stdout()
        print(f"bat-opt: error: cannot write standard output ({e.strerror or e})", file=sys.stderr)
        return EXIT_USAGE


def _silence_stdout() -> None:
    """Point standard output at /dev/null so that the interpreter's final flush of the unwritten
    buffer raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
