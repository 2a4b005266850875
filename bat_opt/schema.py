"""One declaration per problem-file key: its kind, unit, bounds, help and command-line flag.

A table of a problem file is a frozen dataclass whose fields are declared with :func:`key`: the
field's default is the key's default, and the :class:`Key` in the field's metadata is everything
else about it. From that one declaration the problem reader validates a file
(bat_opt.problem), the command line builds its planning flags (bat_opt.cli.common), and the
problem-file reference in docs/ is written (bat_opt.problem.reference_toml and
reference_markdown, checked against the page by the tests). Each layer declares its own table:
the arm's keys live with the arm (bat_opt.model.arm), the throw's with the flight
(bat_opt.model.flight), a shape's with the shape.

Like ``errors`` and ``registry`` this module is a bottom layer: every layer may import it.
"""

from __future__ import annotations

import json
import math

from dataclasses import MISSING, dataclass, field, fields
from typing import Any

__all__ = ["Key", "key", "keys_of", "toml_value", "KINDS"]

#: the kinds of value a key holds: a number, an integer, true/false, a string, a pair of numbers,
#: a [low, high] pair with low < high, and a list of [x, y] vertices
KINDS = ("float", "int", "bool", "str", "vec2", "range", "vertices")

_BARE_KEY = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def toml_value(v) -> str:
    """``v`` written as TOML writes it (``true``, ``"rigid"``, ``[1.5, 0.1]``, ``nan``,
    ``{a = 1}``): errors echo a problem file's value in the language the user wrote it in, not as
    Python prints it (``True``, ``'rigid'``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        # a TOML basic string: JSON's escapes (\" \\ \n \t \uXXXX) are TOML's
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        key_ = lambda k: k if k and set(k) <= _BARE_KEY else toml_value(str(k))  # noqa: E731
        return "{" + ", ".join(f"{key_(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    if hasattr(v, "isoformat"):   # TOML's dates and times (tomllib: datetime, date, time)
        return v.isoformat()
    return str(v)


def _g(v) -> str:
    return f"{v:g}"


def _flat(v) -> list:
    """Every number in ``v``, however nested (a vertex list's coordinates)."""
    if isinstance(v, (list, tuple)):
        return [x for item in v for x in _flat(item)]
    return [v]


@dataclass(frozen=True)
class Key:
    """What a problem-file key holds and what is allowed.

    Bounds come in two sorts. ``lo`` / ``hi`` (open or closed) are what the physics allows
    (a restitution in [0, 1], a mass > 0); ``limit`` is the magnitude beyond which a number does
    not describe a batting problem (a mass up to 1000 kg: the ``MAX_*`` constants of
    bat_opt.problem), so that no value the model computes overflows a float. A key with a
    ``limit`` and no ``lo`` is signed: it must lie in [-limit, limit]. ``norm`` bounds a pair's
    Euclidean norm by ``limit`` instead ("a speed"); ``magnitude`` bounds every number of a
    nested value (a polygon's vertices). A pair's bounds hold for each component.

    ``choices`` (a tuple or a :class:`bat_opt.registry.Registry`, read when a value is checked,
    so that a strategy registered after import is accepted) are the allowed values. ``flag`` is
    the command-line flag that overrides the key in every planning subcommand (None: none),
    ``metavar`` its value's placeholder in ``--help`` (default: N for an integer, else the key's
    name).
    ``example`` is the value the reference shows for a key that has no default; ``default``
    is the default (None: none, or "absent" for an optional key), set by :func:`key`.
    """

    kind: str
    help: str
    unit: str = ""
    lo: float | None = None
    lo_open: bool = False
    hi: float | None = None
    hi_open: bool = False
    limit: float | None = None
    why: str = ""
    norm: str = ""
    magnitude: bool = False
    choices: Any = None
    required: bool = False
    flag: str | None = None
    metavar: str | None = None
    example: Any = None
    default: Any = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Key kind {self.kind!r}: expected one of {', '.join(KINDS)}")

    # --- bounds ------------------------------------------------------------------------------
    def _bounds(self):
        """(lo, lo_open, hi, hi_open) on each component (None: unbounded)."""
        lo, lo_open, hi, hi_open = self.lo, self.lo_open, self.hi, self.hi_open
        if self.limit is not None and not (self.norm or self.magnitude):
            if lo is None:
                lo, lo_open = -self.limit, False
            if hi is None or self.limit < hi:
                hi, hi_open = self.limit, False
        return lo, lo_open, hi, hi_open

    def _interval(self) -> str:
        lo, lo_open, hi, hi_open = self._bounds()
        if lo is not None and hi is not None:
            return f"in {'(' if lo_open else '['}{_g(lo)}, {_g(hi)}{')' if hi_open else ']'}"
        if lo is not None:
            return f"{'>' if lo_open else '>='} {_g(lo)}"
        return f"{'<' if hi_open else '<='} {_g(hi)}"

    def allowed(self) -> str:
        """What is allowed, in words, for the reference ("in (0, 1000] kg", "one of ...")."""
        unit = f" {self.unit}" if self.unit else ""
        if self.choices is not None:
            return "one of " + ", ".join(toml_value(c) for c in self.choices)
        if self.norm:
            return f"{self.norm} <= {_g(self.limit)}{unit}"
        if self.magnitude:
            return f"at most {_g(self.limit)}{unit} in magnitude"
        if self.lo is None and self.hi is None and self.limit is None:
            return {"bool": "true or false", "range": "[low, high], low < high", "vertices": "[x, y] pairs"}.get(
                self.kind, "any")
        each = "each component " if self.kind in ("vec2", "range") else ""
        integer = "an integer " if self.kind == "int" else ""
        return f"{each}{integer}{self._interval()}{unit}"

    def violation(self, v) -> str | None:
        """What is wrong with ``v`` (already of this key's kind), as the end of an error line
        ("must be > 0 kg"), or None if it is allowed."""
        unit = f" {self.unit}" if self.unit else ""
        why = f" {self.why}" if self.why else ""
        if self.choices is not None:
            if v in self.choices:
                return None
            return "must be one of " + ", ".join(toml_value(c) for c in self.choices)
        if self.norm:
            if math.hypot(*v) <= self.limit:
                return None
            return f"must be {self.norm} <= {_g(self.limit)}{unit}{why}"
        if self.magnitude:
            if all(abs(x) <= self.limit for x in _flat(v)):
                return None
            return f"must be at most {_g(self.limit)}{unit} in magnitude{why}"
        lo, lo_open, hi, hi_open = self._bounds()
        parts = v if self.kind in ("vec2", "range") else (v,)
        if self.kind not in ("float", "int", "vec2", "range") or (lo is None and hi is None):
            return None
        low_ok = all(lo is None or (x > lo if lo_open else x >= lo) for x in parts)
        high_ok = all(hi is None or (x < hi if hi_open else x <= hi) for x in parts)
        if low_ok and high_ok:
            return None
        if len(parts) == 2:
            return f"must have both components {self._interval()}{unit}{why}"
        integer = "an integer " if self.kind == "int" else ""
        if self.lo is not None and self.hi is None and self.limit is not None:
            # a physical lower bound with a sanity limit above: say which one the value broke
            if not low_ok:
                return f"must be {integer}{'>' if self.lo_open else '>='} {_g(self.lo)}{unit}"
            return f"must be at most {_g(self.limit)}{unit}{why}"
        return f"must be {integer}{self._interval()}{unit}{why}"


def key(default=MISSING, *, kind: str, help: str, **spec):
    """A dataclass field declaring a problem-file key: ``default`` is its default (none: the key
    is required), the rest is its :class:`Key`."""
    k = Key(kind, help, required=default is MISSING, default=None if default is MISSING else default, **spec)
    return field(default=default, metadata={"key": k})


def keys_of(cls) -> dict[str, Key]:
    """The keys a table's dataclass declares, in declaration order (fields without a
    :class:`Key` are not problem-file keys)."""
    return {f.name: f.metadata["key"] for f in fields(cls) if "key" in f.metadata}
