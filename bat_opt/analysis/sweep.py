"""Parameter studies: the closed loop (Table II's success rate) over a grid of problem settings.

A sweep takes ``--param TABLE.KEY=VALUES`` specifications, where VALUES is ``START:STOP:COUNT``
(COUNT evenly spaced numbers, both ends included) or a comma-separated list of TOML values
(``0.002,0.005,0.01``, ``"rigid","paper"`` or bare words ``rigid,paper``; a list value such as a
target is written in brackets and the values separated by ``;``: ``[1.5,0.1];[2.0,0.5]``). Every
combination of the values is a problem, built from the problem file's tables with the keys
replaced and validated by the problem schema, and simulated with the same throws (the same
seed); the success rate of the planned throws is reported with its 95 % Wilson interval.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass

import numpy as np

from bat_opt.errors import BatOptError
from bat_opt.parallel import SCHEDULER_LOCAL, run_tasks
from bat_opt.problem import ProblemError, problem_from_dict, toml_value
from bat_opt.sim.closed_loop import Z95, LoopSettings, summarize, throw_task, wilson  # noqa: F401 (Z95, wilson: re-exported)
from bat_opt.sim.truth import with_truth
from bat_opt.sim.world import random_hand_throws
from bat_opt.sim.worlds import WORLD_TABLES, WorldError, world_from_dict

#: combinations of a sweep, at most
MAX_COMBINATIONS = 1000
#: values of one parameter, at most
MAX_VALUES = 100


class SweepError(BatOptError, ValueError):
    """An invalid --param specification; the message names it and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One swept key: ``table.key`` and its values."""

    table: str
    key: str
    values: tuple

    @property
    def name(self) -> str:
        return f"{self.table}.{self.key}"


def _value(text: str, spec: str):
    """One value: a TOML value, or a bare word as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(c.isalnum() or c in "-_" for c in text):
            return text
        raise SweepError(f"--param {spec}: {text!r} is not a value (a number, a word, a quoted string or a "
                         f"[list])") from None


def parse_param(spec: str) -> Param:
    """``TABLE.KEY=VALUES`` (see the module docstring) as a :class:`Param`."""
    name, sep, values = spec.partition("=")
    table, dot, key = name.strip().partition(".")
    if not sep or not dot or not table or not key or not values.strip():
        raise SweepError(f"--param {spec}: expected TABLE.KEY=VALUES, e.g. task.restitution=0.4:1.0:7")
    values = values.strip()
    if values.count(":") == 2 and not values.startswith("["):
        a, b, n = values.split(":")
        try:
            lo, hi, count = float(a), float(b), int(n)
        except ValueError:
            raise SweepError(f"--param {spec}: START:STOP:COUNT needs two numbers and a whole count") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 1 <= count <= MAX_VALUES):
            raise SweepError(f"--param {spec}: START and STOP must be finite and COUNT in [1, {MAX_VALUES}]")
        out = tuple(float(v) for v in np.linspace(lo, hi, count))
        if all(float(x).is_integer() for x in (lo, hi)) and (count == 1 or ((hi - lo) / (count - 1)).is_integer()):
            out = tuple(int(round(v)) for v in out)   # whole steps between whole ends: integers (samples, ...)
    else:
        parts = values.split(";") if values.startswith("[") else values.split(",")
        out = tuple(_value(v.strip(), spec) for v in parts)
        if not 1 <= len(out) <= MAX_VALUES:
            raise SweepError(f"--param {spec}: give 1 to {MAX_VALUES} values")
    return Param(table.strip(), key.strip(), out)


#: keys a sweep cannot set: the closed loop chooses the hit time itself
NOT_SWEPT = {"task.hit_time": "the closed loop chooses the hit time itself (Algorithm 1)"}
#: the tables of the world (bat_opt.sim.worlds): their keys are set in the world, not the problem,
#: and only a world reads them (the ideal truth has none)
REALISTIC_ONLY = tuple(WORLD_TABLES)


def check_truth(params, truth: str) -> None:
    """A swept key the truth does not read would give the same row for every value: refused
    (``truth``: --truth's value, "ideal" having no world)."""
    if truth == "ideal":
        for p in params:
            if p.table in REALISTIC_ONLY:
                raise SweepError(f"--param {p.name}: does not apply under --truth {truth}, which has none of the "
                                 f"world's [{p.table}] keys (every value would give the same rows); give --truth "
                                 f"realistic or a world file")


def _split(combo: dict) -> tuple[dict, dict]:
    """A combination's problem keys and world keys."""
    world = {k: v for k, v in combo.items() if k.split(".", 1)[0] in REALISTIC_ONLY}
    return {k: v for k, v in combo.items() if k not in world}, world


def world_for_combo(source, combo: dict):
    """The world of a combination: the world tables ``source`` (bat_opt.sim.worlds.world_source:
    (tables, name), or None for the ideal truth) with the combination's world keys set, validated;
    an invalid value raises a SweepError that names the parameter."""
    if source is None:
        return None
    data, name = source
    keys = _split(combo)[1]
    try:
        return world_from_dict(with_keys(data, keys), name=name)
    except WorldError as e:
        given = ", ".join(f"{k}={toml_value(v)}" for k, v in keys.items())
        raise SweepError(f"--param {given}: {e}" if given else str(e)) from None


def combinations(params) -> list[dict]:
    """Every combination of the parameters' values, as {name: value}, the last parameter fastest."""
    names = [p.name for p in params]
    for n in names:
        if n in NOT_SWEPT:
            raise SweepError(f"--param {n}: cannot be swept: {NOT_SWEPT[n]}")
    if len(set(names)) != len(names):
        raise SweepError(f"--param: {sorted(n for n in names if names.count(n) > 1)[0]} is swept twice")
    combos = [dict(zip(names, vs)) for vs in itertools.product(*(p.values for p in params))]
    if len(combos) > MAX_COMBINATIONS:
        raise SweepError(f"--param: {len(combos)} combinations; at most {MAX_COMBINATIONS}")
    return combos


def with_keys(data: dict, keys: dict) -> dict:
    """A copy of the file's tables ``data`` with ``keys`` ({"table.key": value}) set; ``data`` is
    left as it is. A key whose table is not a table raises a SweepError."""
    tables = {t: dict(v) if isinstance(v, dict) else v for t, v in data.items()}
    for full, value in keys.items():
        table, key = full.split(".", 1)
        tables.setdefault(table, {})
        if not isinstance(tables[table], dict):
            raise SweepError(f"--param {full}: [{table}] is not a table")
        tables[table][key] = value
    return tables


def problem_for(data: dict, combo: dict, name: str = ""):
    """The problem of the file's tables ``data`` with the combination's keys set
    (:func:`with_keys`), validated; an invalid value raises a SweepError that names the parameter."""
    tables = with_keys(data, _split(combo)[0])
    try:
        return problem_from_dict(tables, name=name)
    except ProblemError as e:
        raise SweepError(f"--param {', '.join(f'{k}={toml_value(v)}' for k, v in combo.items())}: {e}") from None


def run(data: dict, params, throws: int, seed: int, settings, scheduler: str = SCHEDULER_LOCAL,
        workers: int = 1, progress: bool = True, name: str = "", world=None,
        drop: float | None = None) -> list[dict]:
    """Simulate ``throws`` throws for every combination, drawn with ``seed`` around each
    combination's own problem (so the same throws wherever the swept keys do not change the
    throw, its object or the arm's reach; a swept ``throw.*`` key moves them); one row per
    combination with its values, the Table II summary and the success rate of planned throws
    with its 95 % interval. All throws of all combinations are tasks on the same scheduler.
    ``world``: None (the ideal truth) or the world's tables and name
    (bat_opt.sim.worlds.world_source): each combination runs in that world with its own ``sim.*``
    and ``controller.*`` keys set (:func:`world_for_combo`, :func:`bat_opt.sim.truth.with_truth`),
    so those keys sweep the error sources; ``drop`` overrides the camera's drop probability under
    either truth.

    ``settings`` is a LoopSettings or a sequence of them (the modes: plan-once, replan): with more
    than one, every combination runs under each on the same throws, and each row's ``params``
    also holds its ``mode``."""
    runs = list(settings) if isinstance(settings, (list, tuple)) else [settings]
    check_truth(params, "ideal" if world is None else "world")
    combos = combinations(params)
    problems = [problem_for(data, c, name).with_task(hit_time=None) for c in combos]
    worlds = [world_for_combo(world, c) for c in combos]
    hands = [random_hand_throws(np.random.default_rng(seed), throws, around=P) for P in problems]

    def under(S, W):
        return S if W is None and drop is None else with_truth(S, W, seed, drop)

    tasks = [(P, h, under(S, W), seed * 1_000_003 + i, i, False)
             for S in runs for P, W, hand in zip(problems, worlds, hands) for i, h in enumerate(hand)]
    outcomes = run_tasks(throw_task, tasks, scheduler=scheduler, workers=workers, progress=progress, desc="sweep")
    rows = []
    for r, S in enumerate(runs):
        for j, combo in enumerate(combos):
            first = (r * len(combos) + j) * throws
            out = outcomes[first:first + throws]
            values = {**combo, "mode": S.mode} if len(runs) > 1 else combo
            s = summarize(out, ", ".join(f"{k}={v}" for k, v in values.items()))
            k, n = s["table_ii"]["success"]["count"], s["planned"]
            lo, hi = wilson(k, n)
            rows.append({"params": values, "planned": n, "throws": throws, "success": k,
                         "success_rate": k / n if n else math.nan, "ci95": [lo, hi], "summary": s})
    return rows
