"""The ``bat-opt`` command line: one module per subcommand, and ``common`` for what they share.

Exit codes: 0 success, 1 no feasible hit (what each means per subcommand: ``common.EXIT_MEANINGS``,
shown by its --help), 2 invalid input or usage or an output that cannot be written, 130
interrupted (Ctrl-C). User errors print one line naming the key, the value and what is allowed;
never a traceback.
"""

from __future__ import annotations

import os
import sys
import warnings

import numpy as np

from bat_opt import __version__
from bat_opt.cli import compare, export, poses, simulate, solve, sweep
from bat_opt.cli.common import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Parser, exit_codes, interrupted_line
from bat_opt.errors import BatOptError
from bat_opt.parallel import Interrupted, SchedulerError

#: the subcommands, in the order --help lists them
COMMANDS = (solve, poses, compare, export, simulate, sweep)
#: what the tasks of each subcommand's run are (bat_opt.parallel.run_tasks), for a Ctrl-C's line
TASKS = {"compare": "problems", "simulate": "throws", "sweep": "throws"}


def build_parser() -> Parser:
    """The argument parser of every subcommand."""
    ap = Parser(prog="bat-opt", description="Plan how a 2-DOF arm bats a flying 2D object to a target.")
    ap.add_argument("--version", action="version", version=f"bat-opt {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_arguments(sub.add_parser(command.NAME, help=command.HELP, epilog=exit_codes(command.NAME)))
    return ap


def main(argv=None) -> int:
    """Run ``bat-opt ARGV``; returns the exit code (0, 1, 2 or 130, see the module docstring)."""
    if sys.stderr is None:   # started with standard error closed (2>&-): errors go nowhere, not into the data
        sys.stderr = open(os.devnull, "w")
    args = build_parser().parse_args(argv)
    run = {command.NAME: command.run for command in COMMANDS}[args.command]
    if sys.stdout is None:
        # started with standard output closed (>&-): every command reports there; refuse before any
        # work rather than compute and print into nothing
        print("bat-opt: error: standard output is closed; redirect it (>/dev/null to discard the report, or to "
              "a file)", file=sys.stderr)
        return EXIT_USAGE
    try:
        # numpy's floating-point warnings are not the user's business: inputs are bounded by the
        # schema, and a result that overflows is reported by the checks, not by a warning
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            code = run(args)
            sys.stdout.flush()
        return code
    except SchedulerError as e:   # its message starts at the address: name the option
        print(f"bat-opt: error: --scheduler {e}", file=sys.stderr)
        return EXIT_USAGE
    except BatOptError as e:   # every other error of ours (a problem, an option, a missing extra, ...)
        print(f"bat-opt: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        _silence_stdout()
        return EXIT_OK
    except OSError as e:
        if e.filename is not None:   # a file (its writes are checked: this is a last resort)
            print(f"bat-opt: error: {e.filename}: {e.strerror or e}", file=sys.stderr)
            return EXIT_USAGE
        # standard output could not be written (a full disk): say so in one line
        _silence_stdout()
        print(f"bat-opt: error: cannot write standard output ({e.strerror or e})", file=sys.stderr)
        return EXIT_USAGE
    except Interrupted as e:   # Ctrl-C in a run of tasks whose command reports no partial result
        print(interrupted_line(e, TASKS.get(args.command, "tasks")), file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:   # Ctrl-C anywhere else (a solve, a plot being drawn: files are written whole or not)
        print("bat-opt: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED


def _silence_stdout() -> None:
    """Point standard output at /dev/null so that the interpreter's final flush of the unwritten
    buffer raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
