"""The pieces every swing generator shares: limits, trajectory segments, results, the registry.

A swing generator turns a plan's hit state into a :class:`Segment` from rest at the initial
pose to (theta, theta_dot) at t_hit, within the budget t_hit - tau_p of (30) (Sec. III-D); it
returns a :class:`SwingResult` (a failure is a result
with ``ok = False`` and a message, never an exception). Generators register under a name with
:func:`register_generator`; :data:`GENERATORS` is what ``bat-opt export --generator`` offers.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Callable

from bat_opt.model.arm import Arm

#: a sampled limit may be exceeded by this fraction (float round-off in the generators)
LIMIT_RTOL = 1e-6


@dataclass(frozen=True)
class Limits:
    """Per planar joint: |v| [rad/s], |a| [rad/s^2], |j| [rad/s^3] and |torque| [N m] limits
    (from :class:`bat_opt.model.arm.Arm`)."""

    velocity: tuple[float, float]
    acceleration: tuple[float, float]
    jerk: tuple[float, float]
    torque: tuple[float, float]

    @classmethod
    def of(cls, arm: Arm) -> "Limits":
        """The arm's limits: Omega [rad/s], Phi [rad/s^2], jerk [rad/s^3] and torque [N m]."""
        return cls(tuple(arm.omega), tuple(arm.phi), tuple(arm.jerk), tuple(arm.torque))


class Segment:
    """A trajectory piece on [start, start + duration] in planning time (t = 0: planning starts).

    ``jerk_limited`` says whether its jerk is bounded by construction (the checks hold it to
    the jerk limit) or steps (the paper's and TOPP-RA's profiles: reported, not checked).
    """

    name = "segment"
    jerk_limited = True

    def __init__(self, start: float, duration: float):
        self.start, self.duration = float(start), float(duration)

    @property
    def end(self) -> float:
        """Planning time at which the segment ends, start + duration [s]."""
        return self.start + self.duration

    def sample(self, t):
        """(q, dq, ddq), each (len(t), 2) [rad, rad/s, rad/s^2], at planning times t [s]
        inside the segment."""
        raise NotImplementedError

    def shifted(self, dt: float) -> "Segment":
        """The same segment starting ``dt`` seconds later (a copy)."""
        out = copy.copy(self)
        out.start = self.start + dt
        return out


@dataclass(frozen=True)
class SwingResult:
    """A generator's answer: the swing segment, or why there is none."""

    ok: bool
    generator: str
    message: str = ""
    segment: Segment | None = None
    time_optimal: float = math.nan   #: the generator's shortest swing [s]
    budget: float = math.nan         #: the longest swing (30) allows, t_hit - tau_p [s]


#: a generator maps (problem, plan, limits) to a SwingResult
Generator = Callable[..., SwingResult]

#: name -> generator, in registration order
GENERATORS: dict[str, Generator] = {}
#: name -> the swing model of (29) a generator can follow, for those that follow only one
FOLLOWS: dict[str, str] = {}


def register_generator(name: str, follows: str | None = None):
    """Decorator: offer ``fn(problem, plan, limits) -> SwingResult`` under ``name``; ``follows``
    names the one swing model of (29) (bat_opt.problem.SWING_MODELS) whose plans it can make a
    swing for, if it cannot follow every one."""
    def deco(fn):
        if name in GENERATORS:
            raise ValueError(f"swing generator {name!r} is already registered")
        GENERATORS[name] = fn
        if follows is not None:
            FOLLOWS[name] = follows
        return fn
    return deco
