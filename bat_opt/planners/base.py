"""The planner protocol and the registry of planners by name.

A planner maps a :class:`bat_opt.problem.Problem` and its options to a verified
:class:`bat_opt.plan.Plan`; "no feasible hit" is a plan with a status, not an exception. The
discretised planner (this package) registers itself; planners outside bat_opt (the NLP
formulations) are found through the ``bat_opt.planners`` entry-point group of the installed
distributions and loaded on first use, so that listing names imports nothing.
"""

from __future__ import annotations

import dataclasses
import math
import os
from importlib.metadata import entry_points
from typing import ClassVar, Protocol, runtime_checkable

from bat_opt.errors import BatOptError, InvalidArgument

#: the entry-point group that names planners defined outside bat_opt
ENTRY_POINTS = "bat_opt.planners"


#: a planner's progress bar (a scan's hit times, a multi-start's solves) appears, on a terminal
#: only, once the work has run this long [s]; the environment variable BAT_OPT_PROGRESS_DELAY
#: overrides it (0: at once)
PROGRESS_DELAY = 2.0


def progress_delay() -> float:
    """The delay [s] before a planner's progress bar appears: BAT_OPT_PROGRESS_DELAY if set (a
    number of seconds >= 0), else :data:`PROGRESS_DELAY`."""
    raw = os.environ.get("BAT_OPT_PROGRESS_DELAY")
    if raw is None:
        return PROGRESS_DELAY
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise InvalidArgument(f"BAT_OPT_PROGRESS_DELAY = {raw!r}: expected a number of seconds >= 0")
    return value


class PlannerError(BatOptError, ValueError):
    """An unknown planner or an invalid planner option; the message names it and what is allowed."""


@runtime_checkable
class Planner(Protocol):
    """What the CLI, ``compare`` and the closed loop need of a planner.

    Attributes
    ----------
    name : str
        The registry name (``--planner NAME``).
    Options : type
        A frozen dataclass of the planner's options with their defaults; it validates its
        values on construction (raising :class:`PlannerError`).
    warm_start : bool
        ``solve`` accepts ``warm``: the ``solver_state`` of a neighbouring plan (the previous
        camera frame's) to start from.
    fixed_time : bool
        It plans at one hit time: given as ``options.hit_time``, or else chosen by the
        discretised scan. ``compare`` gives it the discretised planner's hit time.
    incremental_scan : bool
        Its options take ``max_hit_times`` and ``scan_from``, so a scan can be spread over
        camera frames (the closed loop).
    compares_with : tuple[str, ...]
        The planners ``compare`` measures its energies against.
    """

    name: str
    Options: ClassVar[type]
    warm_start: bool
    fixed_time: bool
    incremental_scan: bool
    compares_with: tuple

    def solve(self, problem, options=None, warm=None):
        """Plan a hit for ``problem`` with ``options`` (an ``Options``; None: the defaults)."""

    def prepare(self, problem) -> None:
        """Build whatever the planner caches for problems of this structure (solvers), so that
        the first timed solve does not include it."""


_REGISTRY: dict[str, Planner] = {}


def register(planner: Planner) -> Planner:
    """Make ``planner`` available under ``planner.name`` (registering the same object twice is
    allowed; another object under a taken name is an error)."""
    missing = [a for a in ("name", "Options", "warm_start", "fixed_time", "incremental_scan", "compares_with",
                           "solve", "prepare") if not hasattr(planner, a)]
    if missing:
        raise TypeError(f"planner {planner!r} lacks {', '.join(missing)}")
    if not (dataclasses.is_dataclass(planner.Options) and planner.Options.__dataclass_params__.frozen):
        raise TypeError(f"planner {planner.name!r}: Options must be a frozen dataclass")
    known = _REGISTRY.get(planner.name)
    if known is not None and known is not planner:
        raise ValueError(f"planner {planner.name!r} is already registered")
    _REGISTRY[planner.name] = planner
    return planner


def _plugins():
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINTS)}


def planner_names() -> list[str]:
    """Every planner name: the registered ones, then the installed plugins', without loading."""
    return list(dict.fromkeys([*_REGISTRY, *_plugins()]))


def get_planner(name: str) -> Planner:
    """The planner registered as ``name``, loading a plugin on first use."""
    if name not in _REGISTRY:
        ep = _plugins().get(name)
        if ep is None:
            raise PlannerError(f"planner {name!r}: expected one of {', '.join(planner_names())}")
        register(ep.load())
    return _REGISTRY[name]


def make_options(planner: Planner, **values):
    """``planner.Options(**values)``, with an unknown option an error that names the planner's
    options (None values are left at their defaults)."""
    names = [f.name for f in dataclasses.fields(planner.Options)]
    unknown = [k for k in values if k not in names]
    if unknown:
        raise PlannerError(f"planner {planner.name!r}: unknown option {unknown[0]!r}; its options are "
                           f"{', '.join(names)}")
    return planner.Options(**{k: v for k, v in values.items() if v is not None})


def cli_option(help_: str, choices=()) -> dict:
    """The ``metadata`` of an ``Options`` field that the command line offers as ``--NAME`` on
    every subcommand that plans (``help_`` its one-line help, ``choices`` its values, if a fixed
    set): ``starts: str = field(default="best", metadata=cli_option("...", ("best", "all")))``."""
    return {"cli": {"help": help_, "choices": tuple(choices)}}


@dataclasses.dataclass(frozen=True)
class CliOption:
    """A planner option offered on the command line: its name, help and choices (the union over
    the planners that declare it, in their order), and each declaring planner's default."""

    name: str
    help: str
    choices: tuple
    defaults: dict   #: planner name -> its default


def cli_options(names=None) -> list[CliOption]:
    """The options the planners ``names`` (default: every registered and installed planner)
    declare for the command line with :func:`cli_option`, in order of first declaration."""
    found: dict[str, CliOption] = {}
    for name in (planner_names() if names is None else names):
        planner = get_planner(name)
        for f in dataclasses.fields(planner.Options):
            meta = f.metadata.get("cli")
            if meta is None:
                continue
            known = found.get(f.name)
            choices = tuple(dict.fromkeys([*(known.choices if known else ()), *meta["choices"]]))
            defaults = {**(known.defaults if known else {}), planner.name: f.default}
            found[f.name] = CliOption(f.name, known.help if known else meta["help"], choices, defaults)
    return list(found.values())


def options_error(planner_name: str, option: str, value, want: str) -> PlannerError:
    """The error for one invalid option value."""
    return PlannerError(f"planner {planner_name!r}: option {option} = {value!r}: {want}")
