"""The object's free flight: the :class:`Flight` protocol, the drag-free flight, the reach window.

The paper's planner assumes a drag-free flight under gravity (Sec. II-C, eq. (11): the centre
moves as o + V t - (0, g t^2 / 2), the spin is constant); the simulated truth
and the Kalman filter's predictions add air drag (:mod:`bat_opt.model.drag`). Every flight
answers ``at(t)`` with the state (x, y, vx, vy, angle, omega) in the frame of docs/model.md,
sec. 1 (J1 at the origin, x towards the target, y up; SI units), and :func:`reach_window`
finds when any of them is within reach of the bat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from bat_opt.schema import key
from bat_opt.model.constants import GRAVITY, MAX_ANGLE, MAX_DISTANCE, MAX_SPEED, MAX_SPIN

#: Sampling step of :func:`reach_window` before bisection [s]: the object moves under 1 cm
#: per step at 10 m/s, far less than any bat-reach disc it is tested against.
REACH_STEP = 1e-3
#: Bisection steps that refine each end of the reach window (2^-50 of REACH_STEP).
REACH_BISECTIONS = 50


@runtime_checkable
class Flight(Protocol):
    """A flight of the object's centre of mass and orientation.

    ``at(t)`` takes times [s] (any array shape; t = 0 when planning starts) and returns the
    tuple (x, y, vx, vy, angle, omega) of arrays of that shape [m, m/s, rad, rad/s].
    ``horizon`` is the last time the flight is defined for [s] (inf for a closed form).
    """

    horizon: float

    def at(self, t):
        """State (x, y, vx, vy, angle, omega) [m, m, m/s, m/s, rad, rad/s] at times t [s]."""
        ...


def flight_state(x0, y0, vx0, vy0, angle0, omega0, g, t):
    """(x, y, vx, vy, angle, omega) [m, m, m/s, m/s, rad, rad/s] at time t [s] of a drag-free
    flight (11) under gravity g [m/s^2] from the state (x0, y0, vx0, vy0, angle0, omega0) at
    t = 0 (numpy or CasADi: the free-time NLP makes t a decision variable)."""
    return (x0 + vx0 * t, y0 + vy0 * t - 0.5 * g * t * t, vx0 + 0.0 * t, vy0 - g * t,
            angle0 + omega0 * t, omega0 + 0.0 * t)


@dataclass(frozen=True)
class FreeFlight:
    """The paper's flight: gravity only, constant spin, from the state at t = 0 (a problem
    file's ``[throw]`` table: its keys are the fields declared with bat_opt.schema.key; g is
    the problem's model.gravity)."""

    #: centre of mass at t = 0 [m]
    position: tuple[float, float] = key(kind="vec2", help="centre of mass", unit="m", limit=MAX_DISTANCE,
                                        why="(a throw from farther away is not a batting problem)")
    velocity: tuple[float, float] = key(kind="vec2", help="velocity of the centre of mass", unit="m/s",
                                        limit=MAX_SPEED, norm="a speed", why="(faster is not a batting problem)")
    #: body rotation at t = 0 [rad]
    angle: float = key(0.0, kind="float", help="body rotation", unit="rad", limit=MAX_ANGLE)
    angular_velocity: float = key(0.0, kind="float", help="spin", unit="rad/s", limit=MAX_SPIN)
    g: float = GRAVITY                #: [m/s^2]

    horizon = math.inf

    @classmethod
    def through(cls, state, t: float, g: float = GRAVITY) -> "FreeFlight":
        """The drag-free flight that is in ``state`` (x, y, vx, vy, angle, omega) at time t
        (the flight flown backwards to t = 0)."""
        x, y, vx, vy, phi, w = (float(v) for v in state)
        vy0 = vy + g * t
        return cls((x - vx * t, y - vy0 * t + 0.5 * g * t * t), (vx, vy0), phi - w * t, w, g)

    @property
    def state0(self) -> tuple[float, float, float, float, float, float]:
        """(x, y, vx, vy, angle, omega) at t = 0."""
        return (*self.position, *self.velocity, self.angle, self.angular_velocity)

    def at(self, t):
        """The closed form (11) (:func:`flight_state`) at times t [s] (any array shape): the tuple
        (x, y, vx, vy, angle, omega) [m, m, m/s, m/s, rad, rad/s]."""
        (x0, y0), (vx0, vy0) = self.position, self.velocity
        return flight_state(x0, y0, vx0, vy0, self.angle, self.angular_velocity, self.g,
                            np.asarray(t, dtype=float))


def reach_window(flight, radius: float, horizon: float = 10.0, dt: float = REACH_STEP):
    """(t_in, t_out) [s]: the first and last time t >= 0 at which the centre of ``flight`` is
    within ``radius`` [m] of J1, or None if it never is (``horizon``, ``dt`` [s]).

    The flight is sampled every ``dt`` until it is below -radius and falling (under gravity,
    with or without drag, it can never come back), or until ``horizon`` or the flight's own
    horizon; both ends are then refined by bisection.
    """
    horizon = min(horizon, getattr(flight, "horizon", math.inf))
    chunk = 1024
    first = last = None       # sample indices inside the disc
    n_samples = int(math.floor(horizon / dt)) + 1
    for start in range(0, n_samples, chunk):
        t = dt * np.arange(start, min(start + chunk, n_samples))
        x, y, _, vy = (np.asarray(v) for v in flight.at(t)[:4])
        inside = np.flatnonzero(np.hypot(x, y) <= radius)
        if inside.size:
            first = start + inside[0] if first is None else first
            last = start + inside[-1]
        if y[-1] < -radius and vy[-1] < 0:
            n_samples = start + len(t)
            break
    if first is None:
        return None

    # both ends bisected at once (one flight evaluation per step for the two): the entry's bracket
    # keeps its upper end inside the disc, the exit's its lower end
    ends = [(dt * (first - 1), dt * first, True)] if first != 0 else []
    ends += [(dt * last, dt * (last + 1), False)] if last != n_samples - 1 else []
    lo, hi, inside_at_hi = (np.array(v) for v in zip(*ends)) if ends else (np.empty(0),) * 3
    for _ in range(REACH_BISECTIONS if ends else 0):
        mid = 0.5 * (lo + hi)
        if np.all((mid == lo) | (mid == hi)):
            break       # no double lies between the ends: the steps left would change nothing
        xm, ym = flight.at(mid)[:2]
        up = (np.hypot(xm, ym) <= radius) == inside_at_hi
        lo, hi = np.where(up, lo, mid), np.where(up, mid, hi)
    refined = iter(np.where(inside_at_hi, hi, lo))
    t_in = 0.0 if first == 0 else next(refined)
    t_out = dt * last if last == n_samples - 1 else next(refined)
    return float(t_in), float(t_out)


def closest_approach(ox, oy, Vx, Vy, dx, dy, g):
    """min over t >= 0 of |o + V t - (0, g t^2 / 2) - d| for a drag-free flight from o = (ox, oy)
    [m] with velocity V = (Vx, Vy) [m/s] to the point d = (dx, dy) [m]: (t [s], distance [m]). d/dt of the square is a cubic in t, solved by numpy.roots
    (eigenvalues), not the planner's closed-form cubic solver, so that a check built on it does
    not share the planner's numerics."""
    ex, ey = ox - dx, oy - dy
    # (ex + Vx t) Vx + (ey + Vy t - g t^2/2)(Vy - g t) = 0
    r = np.roots([0.5 * g * g, -1.5 * g * Vy, Vx * Vx + Vy * Vy - g * ey, ex * Vx + ey * Vy])
    roots = r[np.abs(r.imag) <= 1e-9 * (1.0 + np.abs(r))].real
    ts = np.concatenate([[0.0], roots[np.isfinite(roots) & (roots >= 0)]])
    dist = np.hypot(ex + Vx * ts, ey + Vy * ts - 0.5 * g * ts * ts)
    j = int(np.argmin(dist))
    return float(ts[j]), float(dist[j])
