"""What every ``bat-opt`` subcommand shares: exit codes, argument groups, problem loading,
option validation through the problem schema, and plot files."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import shutil
import subprocess
import tempfile
from pathlib import Path

from bat_opt.errors import BatOptError
from bat_opt.parallel import MAX_WORKERS, PROGRESS_ALWAYS, PROGRESS_INTERVAL, SCHEDULER_LOCAL, check_scheduler
from bat_opt.planners import PlannerError, get_planner, make_options, planner_names
from bat_opt.planners.base import cli_options
from bat_opt.sim import MODES
from bat_opt.problem import TABLES, ProblemError, check_friction, default_problem, load_problem, toml_value

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2
#: stopped by Ctrl-C (SIGINT): 128 + 2, what a shell reports for a process that SIGINT ended
EXIT_INTERRUPTED = 130

#: what 0 and 1 mean, per subcommand (2 and 130 mean the same everywhere: :data:`EXIT_CODES`)
EXIT_MEANINGS = {
    "solve": "0 a plan was found, 1 no feasible hit (the reason is printed)",
    "poses": "0 feasible poses in the Theta_2 branch the swing runs in, 1 none there (the reason is printed)",
    "export": "0 the trajectory was written and passed its checks, 1 no plan, no swing or a failed check (the "
              "reason is printed)",
    "compare": "0 the comparison ran (the summary counts the plans each planner found, none included)",
    "simulate": "0 the throws ran and at least one was planned, 1 none was planned or none comes within reach "
                "(the reason is printed)",
    "sweep": "0 every combination ran (the rows count the plans, none included)",
}
#: what the summary of a stopped run reports, for the subcommands that print one
INTERRUPTED_REPORTS = {
    "compare": ": the summary of the problems done so far, marked as interrupted",
    "simulate": ": the summary of the throws done so far, marked as interrupted",
    "sweep": ": how many throws were done",
}
_SHARED = ("2 invalid input or usage, or an output that cannot be written (one line naming the option or key, "
           "the value and what is allowed, or the file and why), 130 interrupted (Ctrl-C)")
#: shown by ``bat-opt --help``; each subcommand's --help shows its own (:func:`exit_codes`)
EXIT_CODES = f"exit codes: 0 success and 1 no feasible hit (each command's --help says what they mean there), {_SHARED}"


def exit_codes(command: str) -> str:
    """The exit codes of ``command`` as its --help shows them."""
    return f"exit codes: {EXIT_MEANINGS[command]}, {_SHARED}{INTERRUPTED_REPORTS.get(command, '')}"

#: the largest counts the CLI accepts (a run beyond them would take days or exhaust memory)
MAX_RANDOM = 100_000       #: compare --random
MAX_THROWS = 100_000       #: simulate --throws
MAX_PLOT_TIMES = 200       #: poses --plot-times COUNT
MAX_SEED = 2**63 - 1       #: --seed


class UsageError(BatOptError):
    """A usage error of the command line: the message names the option, the value and what is allowed."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help shows each option's default: "(default: ...)" where one is set and the help line
    does not say it already (None means "from the problem file", which the help line says)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or action.default is False or action.default is argparse.SUPPRESS \
                or "default" in text:
            return text
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2, no traceback), defaults and exit codes in --help."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        kwargs.setdefault("epilog", EXIT_CODES)
        super().__init__(*args, **kwargs)

    def error(self, message):  # argparse's own usage errors: exit 2, one line, no traceback
        """Print argparse's message as one line and exit 2."""
        self.print_usage(sys.stderr)
        print(f"bat-opt: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def bounded_int(flag: str, lo: int, hi: int, what: str = ""):
    """argparse type: an integer in [lo, hi], else an error that names the flag and the range."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text}: must be an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{text}: must be an integer in [{lo}, {hi}]{what}")
        return v
    parse.__name__ = "integer"
    return parse


def scheduler_name(value: str) -> str:
    """argparse type of --scheduler: "local" or tcp://HOST:PORT."""
    why = check_scheduler(value)
    if why:
        raise argparse.ArgumentTypeError(f"{value}: {why}")
    return value


def scheduler_args(p):
    """--scheduler and --workers: where the tasks of a run (throws, problems) are computed."""
    p.add_argument("--scheduler", default=SCHEDULER_LOCAL, type=scheduler_name, metavar="ADDRESS",
                   help="'local' (an embedded Dask LocalCluster of --workers processes) or the address "
                        "tcp://HOST:PORT of an existing Dask scheduler")
    p.add_argument("--workers", type=bounded_int("--workers", 1, MAX_WORKERS), default=1, metavar="N",
                   help="worker processes of the local cluster; 1 runs in this process with no cluster")


def check_workers(args) -> None:
    """--workers sizes the local cluster only: with a scheduler address it cannot apply."""
    if args.scheduler != SCHEDULER_LOCAL and args.workers != 1:
        raise UsageError(f"--workers {args.workers}: applies to --scheduler local only (the cluster at "
                         f"{args.scheduler} has its own workers)")


def progress_arg(p):
    """--progress: progress of the run's tasks also where standard error is not a terminal."""
    p.add_argument("--progress", action="store_true",
                   help="show progress even when standard error is not a terminal (a log): there, a plain line "
                        f"every {PROGRESS_INTERVAL:g} s and one at the end (default: a bar on a terminal only)")


def progress_of(args):
    """The ``progress`` argument of :func:`bat_opt.parallel.run_tasks` that ``args`` asks for."""
    return PROGRESS_ALWAYS if getattr(args, "progress", False) else True


def interrupted_line(e, what: str, unwritten=()) -> str:
    """The one line of a run that Ctrl-C stopped (``e`` a bat_opt.parallel.Interrupted): how many
    of its tasks (``what``: "throws", "problems") were done, and the files not written."""
    files = [f for f in unwritten if f]
    return (f"bat-opt: interrupted (Ctrl-C): {e.done} of {e.total} {what} done"
            + (f"; not written: {', '.join(files)}" if files else ""))


def seed_arg(p):
    """--seed S, a non-negative integer."""
    p.add_argument("--seed", type=bounded_int("--seed", 0, MAX_SEED), default=0, metavar="S",
                   help="seed of the random generator (the same seed gives the same run)")


def problem_arg(p):
    """The optional problem file."""
    p.add_argument("problem", nargs="?", metavar="PROBLEM.toml",
                   help="problem file (TOML); default: the built-in Figs. 5-6 ellipse throw")


def planner_name(value: str) -> str:
    """argparse type of --planner: a registered planner's name."""
    if value not in planner_names():
        raise argparse.ArgumentTypeError(f"unknown planner {value!r}; choose from {', '.join(planner_names())}")
    return value


def planner_arg(p, help_=None):
    """--planner NAME, validated against the registry."""
    p.add_argument("--planner", default="discretised", metavar="NAME", type=planner_name,
                   help=help_ or "planner: " + ", ".join(planner_names()))


#: the problem keys every subcommand that plans takes as flags, each declared once: (flag,
#: table, key, help, argparse keywords). A value is checked by the problem's own schema (the
#: error names the flag), so no bound is kept here; choices are the registries themselves.
def _flag_kwargs(name: str, k) -> dict:
    """argparse's keywords for the flag of the problem key ``name`` (:class:`bat_opt.schema.Key`)."""
    if k.kind == "bool":
        return {"action": "store_true", "default": None}
    if k.choices is not None:
        return {"choices": k.choices}
    return {"type": {"int": int, "float": float}[k.kind],
            "metavar": k.metavar or ("N" if k.kind == "int" else name.upper())}


#: (flag, table, key, help, argparse keywords) of every problem key that declares a flag
#: (bat_opt.schema.Key.flag), in the problem file's table order: generated from the schema, so a
#: key that gains a flag is accepted by every planning subcommand, with its help and choices
PROBLEM_FLAGS = tuple((k.flag, table, name, k.help, _flag_kwargs(name, k))
                      for table, t in TABLES.items() for name, k in t.keys.items() if k.flag)


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def model_args(p, skip=()):
    """The problem keys a run may override (:data:`PROBLEM_FLAGS`, but those in ``skip``)."""
    for flag, table, key, help_, kw in PROBLEM_FLAGS:
        if flag not in skip:
            p.add_argument(flag, **kw, help=f"{help_} (overrides [{table}] {key})")


def planning_args(p):
    """The flags of every subcommand that plans, the same everywhere: --hit-time, the planners'
    own options (:func:`planner_option_args`) and the problem keys (:func:`model_args`)."""
    hit_time_arg(p)
    planner_option_args(p)
    model_args(p)


def planner_option_args(p):
    """One flag per option a planner declares for the command line
    (bat_opt.planners.base.cli_option): its choices and its help come from the planners."""
    for opt in cli_options():
        defaults = ", ".join(f"{name}: {value}" for name, value in opt.defaults.items())
        p.add_argument(f"--{opt.name.replace('_', '-')}", choices=opt.choices or None, metavar=None,
                       help=f"{opt.help}; an option of the planners {', '.join(opt.defaults)} (default: the "
                            f"planner's, {defaults})")


def planner_options(args, planners, flag_of_planners: str = "--planner") -> dict:
    """The planner options given on the command line, as keyword arguments for the planners
    ``planners``: each must be taken by at least one of them, and each taker must accept its value
    (its ``Options`` validate it); the error names the flag."""
    given = {}
    for opt in cli_options():
        value = getattr(args, opt.name, None)
        if value is None:
            continue
        flag = f"--{opt.name.replace('_', '-')}"
        takers = [n for n in planners if opt.name in get_planner(n).Options.__dataclass_fields__]
        if not takers:
            raise UsageError(f"{flag} {value}: does not apply to {flag_of_planners} {', '.join(planners)}, which take "
                             f"no {opt.name} option (the planners that do: {', '.join(opt.defaults)})")
        for name in takers:
            try:
                make_options(get_planner(name), **{opt.name: value})
            except PlannerError as e:
                raise UsageError(f"{flag} {value}: {e}") from None
        given[opt.name] = value
    return given


def load(args):
    """The problem of ``args`` (file or built-in default) with the command line's overrides
    (:func:`apply_overrides`)."""
    problem = load_problem(args.problem) if args.problem else default_problem()
    return apply_overrides(args, problem)


def load_for_planner(args):
    """What a subcommand that plans one problem (solve, export) plans with: the problem
    (:func:`load`, then --hit-time for ``--planner``, --policy checked) and the planner options
    the command line gives (:func:`planner_options`)."""
    problem = load(args)
    planner = get_planner(args.planner)
    problem = apply_hit_time(args, problem, planner)
    check_policy(args, problem, planner)
    return problem, planner_options(args, [args.planner])


def given_overrides(args) -> dict:
    """The problem keys the command line sets: {(table, key): (flag, value)}."""
    out = {}
    for flag, table, key, _, _ in PROBLEM_FLAGS:
        value = getattr(args, _dest(flag), None)
        if value is not None:
            out[(table, key)] = (flag, value)
    return out


def overrides_of(args) -> dict:
    """The problem keys the command line sets, as {"table.key": value} (for a run's JSON and its
    text header, so that what was planned for is on record)."""
    return {f"{table}.{key}": value for (table, key), (_, value) in given_overrides(args).items()}


def overrides_line(args) -> str:
    """The text header's line of the problem keys the command line sets ("" if none)."""
    given = overrides_of(args)
    return "overrides " + ", ".join(f"{k} = {toml_value(v)}" for k, v in given.items()) if given else ""


def apply_overrides(args, problem, strict: bool = True):
    """``problem`` with the command line's :data:`PROBLEM_FLAGS` applied, each validated
    through the schema (the error names the flag). A sampling flag the object's shape does not
    use is an error (it would be silently ignored), unless ``strict`` is False (``compare``'s mixed
    shapes: it applies where the shape uses it)."""
    changes: dict[str, dict] = {}
    flags: dict[str, dict] = {}
    used = problem.object.shape.sampling
    for (table, key), (flag, value) in given_overrides(args).items():
        if key in ("samples", "vertex_normals") and key != used:
            if strict:
                raise UsageError(f"{flag} {value}: does not apply to shape = \"{problem.object.shape.kind}\", whose "
                                 f"contacts are set by --{used.replace('_', '-')}")
            continue
        changes.setdefault(table, {})[key] = value
        flags.setdefault(table, {})[key] = flag
    build = {"planner": lambda P, c: P.with_settings(**c), "model": lambda P, c: P.with_model(**c),
             "task": lambda P, c: P.with_task(**c)}
    for table, values in changes.items():
        problem = as_flag(lambda: build[table](problem, values), table, values, flags[table])
    return as_flag(lambda: check_friction(problem), "task", {"friction": problem.task.friction})


def check_policy_hit_time(args) -> None:
    """--policy with a --hit-time T is refused: T fixes the hit time, the policy chooses among the
    hit times of a scan."""
    if args.policy is not None and isinstance(args.hit_time, float):
        raise UsageError(f"--policy {args.policy}: does not apply with --hit-time {args.hit_time:g}, which fixes the "
                         f"hit time (the policy chooses among the hit times of a scan); give one or the other")


def check_policy(args, problem, planner) -> None:
    """--policy chooses among the hit times of a scan: refused where no scan runs (a planner that
    does not scan, or a hit time fixed by --hit-time or by the file) or the planner's policy is
    fixed."""
    if args.policy is None:
        return
    fixed = getattr(planner, "policy", None)
    if fixed and args.policy != fixed or not (planner.fixed_time or "policy" in planner.Options.__dataclass_fields__):
        raise UsageError(f"--policy {args.policy}: does not apply to --planner {planner.name}"
                         + (f", whose scan policy is {fixed}" if fixed else ", which does not scan hit times"))
    check_policy_hit_time(args)
    if problem.task.hit_time is not None:
        raise UsageError(f"--policy {args.policy}: does not apply: {args.problem} fixes the hit time (task.hit_time = "
                         f"{problem.task.hit_time:g}; the policy chooses among the hit times of a scan); give "
                         f"--hit-time scan to scan")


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


def check_output_path(flag: str, path) -> Path | None:
    """Before any work: ``path`` names a file that can be written (not a directory, not "-", in an
    existing, writable directory). Returns it as a Path (None stays None)."""
    if path is None:
        return None
    if str(path) == "-":
        raise UsageError(f"{flag} -: give a file name (this option writes a file, not standard output)")
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a directory; give a file name inside it")
    return check_parent(flag, p)


def check_parent(flag: str, p: Path) -> Path:
    """``p``'s directory exists and a file can be created in it (else a UsageError naming the
    flag); returns p. Writability is tried, not asked: a temporary file is created there and
    removed (``os.access`` says yes to root in a read-only /sys and in /proc, and to a full or
    read-only mount)."""
    parent = p.resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {p}: directory {str(p.parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=parent)
    except OSError as e:
        raise UsageError(f"{flag} {p}: directory {str(p.parent)!r} is not writable ({e.strerror or e})") from None
    os.close(fd)
    os.unlink(probe)
    return p


def _same_file(a: str, b: str) -> bool:
    """``a`` and ``b`` (real paths) are one file: the same name, or a hard link."""
    with contextlib.suppress(OSError):
        return a == b or os.path.samefile(a, b)
    return a == b


def check_distinct_outputs(*outputs, inputs=()) -> None:
    """Before any work: no file is given to two output options (``--plot X --animate X`` would
    write one over the other), and no output is one of the problem files ``inputs`` (``--csv
    p.toml`` would destroy the problem). ``outputs``: (flag, path) pairs; None paths are left
    out. One file by any name: ``x.png``, ``./x.png``, a symlink or a hard link to it."""
    given = [(p, os.path.realpath(p)) for p in inputs if p is not None]
    seen = []
    for flag, path in outputs:
        if path is None:
            continue
        real = os.path.realpath(path)
        for problem, problem_real in given:
            if _same_file(real, problem_real):
                raise UsageError(f"{flag} {path}: is the problem file {problem}, which writing it would destroy; "
                                 f"give another file")
        for other_flag, other, other_real in seen:
            if _same_file(real, other_real):
                raise UsageError(f"{flag} {path}: is the file of {other_flag} {other} too; give each output its "
                                 f"own file")
        seen.append((flag, path, real))


#: the value of --hit-time that scans (drops a file's ``task.hit_time``)
SCAN = "scan"


def hit_time_value(text: str):
    """argparse type of --hit-time: a time [s] (checked by the schema) or "scan"."""
    if text == SCAN:
        return SCAN
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text}: must be a hit time in seconds, or '{SCAN}'") from None


def hit_time_arg(p):
    """--hit-time T|scan, and --ignore-hit-time (the same as --hit-time scan)."""
    p.add_argument("--hit-time", type=hit_time_value, metavar="T|scan",
                   help="plan for this hit time [s], or 'scan': as if the problem file set no [task] hit_time "
                        "(scan the hit times as Algorithm 1, or let a planner or the closed loop that chooses the "
                        "hit time choose it) (default: [task] hit_time, else scan)")
    p.add_argument("--ignore-hit-time", action="store_true", help="the same as --hit-time scan")


def scan_asked(args) -> bool:
    """--hit-time scan or --ignore-hit-time (both at once: refused)."""
    if args.ignore_hit_time and args.hit_time is not None:
        what = ("replaces the file's hit time anyway" if isinstance(args.hit_time, float) else
                "says the same")
        raise UsageError(f"--ignore-hit-time: does not apply with --hit-time {args.hit_time}, which {what}; give one "
                         f"or the other")
    return args.ignore_hit_time or args.hit_time == SCAN


def loop_args(p, mode_help: str) -> None:
    """The closed loop's own flags, simulate's and sweep's alike: --mode (plan-once, replan, or
    both, the default), --noiseless and --drop."""
    p.add_argument("--mode", default="both", choices=(*MODES, "both"), help=mode_help)
    p.add_argument("--noiseless", action="store_true", help="no camera or actuation noise")
    p.add_argument("--drop", type=float, default=None, metavar="P",
                   help="probability that a camera frame is dropped (default: 0, or the world's [sim] drop)")


def truth_arg(p, extra: str = "") -> None:
    """--truth ideal | realistic | WORLD.toml, simulate's and sweep's alike."""
    p.add_argument("--truth", default="ideal", metavar="ideal|realistic|WORLD.toml",
                   help="the world the throws fly in, which the filter and the planner do not read: ideal (the "
                        "loop's own models: the camera's noise, the commanded hit plus the actuation noise), "
                        "realistic (the built-in world: per-throw drag, Magnus lift, camera latency, calibration, "
                        "jitter, drops, the WAM's controller in MuJoCo), or a world file ([sim] and [controller] "
                        "tables; docs/truth.md)" + extra)


def check_loop_args(args) -> None:
    """Before any work: --drop is a probability below 1, --workers fits --scheduler
    (:func:`check_workers`) and --planner can plan in the closed loop (one whose scan can be spread
    over camera frames)."""
    if args.drop is not None and not 0.0 <= args.drop < 1.0:
        raise UsageError(f"--drop {args.drop}: must be in [0, 1)")
    check_workers(args)
    closed = [n for n in planner_names() if get_planner(n).incremental_scan]
    if args.planner not in closed:
        raise UsageError(f"--planner {args.planner}: the closed loop plans with one of {', '.join(closed)} (a planner "
                         f"that can spread its scan over camera frames)")


def loop_settings(args) -> list:
    """One bat_opt.sim.closed_loop.LoopSettings per --mode (both: plan-once, then replan), with
    --planner, noiseless with --noiseless."""
    from bat_opt.sim.closed_loop import LoopSettings

    modes = MODES if args.mode == "both" else (args.mode,)
    return [(LoopSettings.noiseless if args.noiseless else LoopSettings)(mode=m, planner=args.planner) for m in modes]


#: why a closed-loop command (simulate, sweep) takes no hit time
LOOP_CHOOSES_HIT_TIME = "the closed loop chooses the hit time itself (Algorithm 1)"


def check_loop_hit_time(args, hit_time, command: str) -> None:
    """The problem file's ``task.hit_time`` (``hit_time``, None if unset) cannot apply to a closed
    loop: refused unless --hit-time scan (or --ignore-hit-time) says to drop it (which in turn
    needs a hit time to drop); a --hit-time T is refused."""
    scan = scan_asked(args)
    if isinstance(args.hit_time, float):
        raise UsageError(f"--hit-time {args.hit_time:g}: does not apply to {command}: {LOOP_CHOOSES_HIT_TIME}")
    if hit_time is not None and not scan:
        raise UsageError(f"task.hit_time = {hit_time:g} ({args.problem}): does not apply to {command}: "
                         f"{LOOP_CHOOSES_HIT_TIME}; remove hit_time from [task], or give --hit-time scan")
    if hit_time is None and scan:
        raise nothing_to_scan(args, args.problem or "the built-in default problem")


def nothing_to_scan(args, where: str) -> UsageError:
    """The refusal of --hit-time scan (or --ignore-hit-time) where ``where`` sets no hit time."""
    flag = "--ignore-hit-time" if args.ignore_hit_time else f"--hit-time {SCAN}"
    return UsageError(f"{flag}: does not apply: {where} sets no [task] hit_time")


def _file_mode(path: Path) -> int:
    """The permissions a written file gets: the old file's, else what the umask allows (a
    temporary file is created private, 0600)."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(flag: str, path, suffix: str = ".tmp"):
    """A temporary path in ``path``'s directory to write to; on success it is synced and renamed
    onto ``path`` with the old file's permissions (or the umask's), on any failure removed (the
    old file, or none, stays). An OSError becomes a one-line UsageError naming ``flag``."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.resolve().parent)
    except OSError as e:   # the directory went away or became read-only since it was checked
        raise UsageError(f"{flag} {path}: cannot write ({e.strerror or e})") from None
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise UsageError(f"{flag} {path}: cannot write ({e.strerror or e})") from None
        raise


def write_file(flag: str, path, content) -> None:
    """Write ``content`` (str or bytes, or a callable that writes to an open binary file) to
    ``path`` atomically (:func:`atomic_path`): a failed write (a full disk) leaves the old file, or
    none, raises a one-line UsageError and leaves no temporary file."""
    with atomic_path(flag, path) as tmp, open(tmp, "wb") as f:
        if callable(content):
            content(f)
        else:
            f.write(content.encode("utf-8") if isinstance(content, str) else content)


def check_plot_path(path):
    """Before any work: ``path`` is a writable file name with an image format matplotlib writes."""
    if path is None:
        return
    p = check_output_path("--plot", path)
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fmts = Figure().canvas.get_supported_filetypes()
    ext = p.suffix.lstrip(".").lower()
    if ext not in fmts:
        raise UsageError(f"--plot {path}: unknown image format {ext or '(no extension)'!r}; use one of "
                         f"{', '.join(sorted(fmts))}")


def save(fig, path) -> str:
    """Save a figure atomically (see :func:`write_file`); returns the line that says where."""
    ext = Path(path).suffix.lstrip(".").lower()
    write_file("--plot", path, lambda f: fig.savefig(f, format=ext, dpi=130, bbox_inches="tight"))
    return f"plot      {path}"


def say(args, line: str) -> None:
    """A report line (where a plot went): on standard output, or on standard error when standard
    output carries data (--json, or an export without --out)."""
    data_on_stdout = getattr(args, "json", False) or (getattr(args, "out", "") is None and hasattr(args, "format"))
    print(line, file=sys.stderr if data_on_stdout else sys.stdout)


def apply_hit_time(args, problem, planner):
    """``--hit-time`` into the problem's task (validated), if the planner takes a hit time;
    ``--hit-time scan`` drops the file's; the file's ``task.hit_time`` is refused by a planner that
    chooses the hit time itself."""
    takes = "hit_time" in planner.Options.__dataclass_fields__
    if scan_asked(args):
        if problem.task.hit_time is None:
            raise nothing_to_scan(args, args.problem or "the built-in default problem")
        return problem.with_task(hit_time=None)
    if args.hit_time is None:
        if problem.task.hit_time is not None and not takes:
            raise UsageError(f"task.hit_time = {problem.task.hit_time:g} ({args.problem}): does not apply to --planner "
                             f"{planner.name}, which chooses the hit time itself; remove hit_time from [task], or "
                             f"give --hit-time scan")
        return problem
    if not takes:
        raise UsageError(f"--hit-time {args.hit_time:g}: does not apply to --planner {planner.name}, which chooses "
                         f"the hit time itself")
    return as_flag(lambda: problem.with_task(hit_time=args.hit_time), "task", {"hit_time": args.hit_time})


def fmt_vec(v, nd=3):
    """A vector as "(x, y)" with nd decimals ("nan" where not finite)."""
    return "(" + ", ".join("nan" if not math.isfinite(x) else f"{x:.{nd}f}" for x in v) + ")"


#: the animation formats, by FILE's extension
ANIMATION_FORMATS = ("gif", "mp4")
#: how the clip is timed (bat_opt.plotting.animation's FPS, SLOWDOWN and MAX_SPAN; a test holds
#: them equal, and this module does not import matplotlib before it is needed)
ANIMATION_TIMING = ("25 fps, 5x slower than real time (0.4 s of swing is 2 s of clip), at most 2 s of real "
                    "time (10 s of clip)")


def animate_arg(p, what: str) -> None:
    """--animate FILE."""
    p.add_argument("--animate", metavar="FILE",
                   help=f"{what}; a GIF (FILE.gif) or, with ffmpeg on the PATH, an MP4 (FILE.mp4), written "
                        f"atomically: {ANIMATION_TIMING}")


def check_animation_path(path) -> Path | None:
    """Before any work: ``path`` is a writable file name ending in .gif, or in .mp4 with ffmpeg on
    the PATH. Returns it as a Path (None stays None)."""
    if path is None:
        return None
    p = check_output_path("--animate", path)
    ext = p.suffix.lstrip(".").lower()
    if ext not in ANIMATION_FORMATS:
        raise UsageError(f"--animate {path}: unknown animation format {ext or '(no extension)'!r}; use .gif, or .mp4 "
                         f"with ffmpeg on the PATH")
    if ext == "mp4" and shutil.which("ffmpeg") is None:
        raise UsageError(f"--animate {path}: an MP4 needs ffmpeg, which is not on the PATH; install it or write a "
                         f".gif")
    import matplotlib

    matplotlib.use("Agg")
    return p


def save_animation(anim, path) -> str:
    """Write the animation ``anim`` (a bat_opt.plotting.animation.BattingAnimation) to ``path``,
    GIF (Pillow) or MP4 (ffmpeg) by its extension, atomically: into a temporary file in the same
    directory, renamed into place (a failure removes it and leaves the old file, or none).
    Returns the line that says where it went."""
    from matplotlib.animation import FFMpegWriter, PillowWriter

    from bat_opt.plotting.animation import FPS, SLOWDOWN

    path = Path(path)
    ext = path.suffix.lstrip(".").lower()
    # the writers take a path and tell the format from its extension: keep it on the temporary file
    try:
        with atomic_path("--animate", path, suffix=f".tmp.{ext}") as tmp:
            anim.save(tmp, writer=PillowWriter(fps=FPS) if ext == "gif" else FFMpegWriter(fps=FPS))
    except subprocess.CalledProcessError as e:
        raise UsageError(f"--animate {path}: ffmpeg failed (exit code {e.returncode})") from None
    n = len(anim.times)
    return f"animation {path} ({n} frames at {FPS} fps, {n / FPS:.2f} s, {SLOWDOWN}x slower than real time)"
