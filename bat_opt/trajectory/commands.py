"""Joint commands for the WAM: the swing to the hit state, the follow-through to rest, checks.

The swing realises the hit state of Sec. III-D (the profile of (27), or a jerk-limited or
time-optimal one within the budget (30)); the follow-through and the checks go beyond the
paper (the post-impact rates of docs/model.md, sec. 5; braking, sec. 7; the WAM, sec. 10).

A plan says where the arm must be, and how fast, at the hit. :func:`build_commands` turns it
into a trajectory sampled at the WAM's control rate (500 Hz):

- the swing, from a registered generator (bat_opt.trajectory.base.GENERATORS: ``ruckig``,
  jerk-limited, the default; ``paper``, the profile of (27); ``toppra``, time-optimal along a
  joint path under velocity, acceleration and torque limits);
- the follow-through: the impact changes the joint rates (rigid model,
  bat_opt.model.arm.joint_velocity_after) and a Ruckig velocity-interface trajectory brakes
  them to zero;
- checks: the hit state at the hit tick, velocity, acceleration, jerk (finite differences),
  torque (inverse dynamics, the model of the impact) and joint ranges at every sample, and the
  peak speeds of the elbow and the bat's tip.

The answer is always a :class:`Commands` with a :class:`CommandStatus`: a plan without a hit or
a swing the generator cannot make is a status and a reason, not another type.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field

import numpy as np

from bat_opt.errors import InvalidArgument
from bat_opt.model import arm as A
from bat_opt.model.constants import CONSTRAINT_TOL
from bat_opt.plan import Plan
from bat_opt.trajectory.base import GENERATORS, LIMIT_RTOL, Limits, SwingResult
from bat_opt.trajectory.ruckig_swing import ruckig_brake
from bat_opt.trajectory.wam import to_wam
from bat_opt.verify import resimulate

#: the hit state at the hit tick: position [rad] and rate [rad/s]
HIT_POSITION_TOL = 1e-4
HIT_VELOCITY_TOL = 1e-3
#: the WAM's safety module faults at this Cartesian speed of the elbow or end point by default [m/s]
WAM_SAFETY_SPEED = 1.0
#: rest after the follow-through that the file still holds [s]
TAIL = 0.1


class CommandStatus(enum.Enum):
    """The outcome of :func:`build_commands`."""

    #: a trajectory exists and every check passed
    OK = "ok"
    #: the trajectory exists but breaks a limit (see Commands.failed())
    CHECK_FAILED = "check_failed"
    #: the plan has no hit to command
    NO_PLAN = "no_plan"
    #: the generator cannot make the swing (see Commands.reason)
    NO_SWING = "no_swing"


@dataclass(frozen=True)
class Commands:
    """The sampled trajectory of one plan (rest, swing, hit, follow-through, rest), or why
    there is none (``status`` NO_PLAN or NO_SWING, the arrays None)."""

    status: CommandStatus
    generator: str
    reason: str = ""
    rate: float = math.nan
    t0: float = math.nan           #: planning time of the first row (the file's t = 0) [s]
    t: np.ndarray = None           #: file time of each row [s]
    q: np.ndarray = None           #: planar joint angles (N, 2) [rad]
    dq: np.ndarray = None          #: (N, 2) [rad/s]
    ddq: np.ndarray = None         #: (N, 2) [rad/s^2]
    #: (N, 2) [N m], the feed-forward: the rigid arm's inverse dynamics plus the drives' armature
    #: and damping as identified (the problem's [wam] armature x ddq + damping x dq)
    torque: np.ndarray = None
    hit_index: int = -1            #: the row at the hit (pre-impact values)
    swing_start: float = math.nan  #: planning time [s]
    swing: SwingResult = None
    velocity_after: tuple = (math.nan, math.nan)   #: joint rates just after the impact [rad/s]
    brake_end: float = math.nan    #: planning time the arm is at rest again [s]
    checks: dict = field(default_factory=dict)     #: name -> (value, limit, ok)
    notes: tuple = ()
    peak_tip_speed: float = math.nan     #: [m/s]
    peak_elbow_speed: float = math.nan   #: [m/s]
    time_s: float = math.nan
    #: the stream is to be sent this many control cycles ahead of its rows' times: the
    #: controller's command latency as identified (the problem's [wam] latency_cycles)
    lead_cycles: int = 0

    @property
    def made(self) -> bool:
        """A trajectory exists (whether or not every check passed)."""
        return self.status in (CommandStatus.OK, CommandStatus.CHECK_FAILED)

    @property
    def ok(self) -> bool:
        """A trajectory exists and every check passed (checks with ok = None are reported only)."""
        return self.status is CommandStatus.OK

    @property
    def t_hit(self) -> float:
        """File time of the hit row [s] (t = 0 at the first row)."""
        return float(self.t[self.hit_index])

    def failed(self) -> dict:
        """The checks that failed: name -> (value, limit, False); empty if all passed."""
        return {k: v for k, v in self.checks.items() if v[2] is False}


def follow_through(problem, plan: Plan, limits: Limits):
    """After the impact: (post-impact joint rates (theta1_dot+, theta2_dot+) [rad/s], braking
    Segment from t_hit or None, message saying why there is none).

    The rates come from the plan's re-simulated impulse (:func:`bat_opt.verify.resimulate`,
    :func:`bat_opt.model.arm.joint_velocity_after`); the brake is :func:`ruckig_brake`'s."""
    P = problem
    sim = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    v_after = A.joint_velocity_after(P.arm, *plan.theta, *plan.theta_dot, sim.a, *sim.contact_normal, sim.impulse)
    brake, why = ruckig_brake(plan.t_hit, plan.theta, v_after, limits)
    return v_after, brake, why


def build_commands(problem, plan: Plan, generator: str = "ruckig", rate: float | None = None,
                   tail: float = TAIL) -> Commands:
    """Sample rest, swing, hit and follow-through at ``rate`` Hz (default: the problem's
    ``[wam] rate``) and check every limit.

    ``generator`` names a registered swing generator; ``tail`` [s] is the rest kept after the
    follow-through. Returns a :class:`Commands`, never raises for an infeasible plan or swing
    (ValueError only for an unknown generator).

    The file's t = 0 is placed so that the hit falls on a control tick (t0 = t_hit minus whole
    cycles, in [0, 1/rate) after planning starts): the row at the hit holds the hit state
    exactly instead of a value interpolated across the impact's velocity jump.
    """
    t_start = time.perf_counter()
    P, arm = problem, problem.arm
    rate = float(rate or P.wam.rate)
    if generator not in GENERATORS:
        raise InvalidArgument(f"generator {generator!r}: expected one of {', '.join(GENERATORS)}")
    if not plan.ok:
        return Commands(CommandStatus.NO_PLAN, generator, f"the plan has no hit: {plan.reason}")
    limits = Limits.of(arm)
    swing = GENERATORS[generator](P, plan, limits)
    if not swing.ok:
        return Commands(CommandStatus.NO_SWING, generator, swing.message, swing=swing)
    v_after, brake, why = follow_through(P, plan, limits)
    dt = 1.0 / rate
    n_hit = int(math.floor(plan.t_hit * rate + 1e-9))
    t0 = plan.t_hit - n_hit * dt
    brake_end = brake.end if brake is not None else plan.t_hit
    n_end = n_hit + int(math.ceil((brake_end - plan.t_hit + tail) * rate))
    ta = t0 + dt * np.arange(n_end + 1)            # planning time of each row
    ta[n_hit] = plan.t_hit
    q = np.tile(np.asarray(P.task.initial_pose, float), (len(ta), 1))
    dq, ddq = np.zeros_like(q), np.zeros_like(q)
    seg = swing.segment
    m = (ta >= seg.start) & (np.arange(len(ta)) <= n_hit)
    q[m], dq[m], ddq[m] = seg.sample(ta[m])
    q[n_hit], dq[n_hit] = plan.theta, plan.theta_dot     # the swing ends exactly in the hit state
    ddq[n_hit] = seg.sample(ta[n_hit:n_hit + 1])[2][0]
    after = np.arange(len(ta)) > n_hit
    if brake is not None:
        q[after], dq[after], ddq[after] = brake.sample(ta[after])
    else:
        q[after], dq[after] = plan.theta, 0.0
    torque = np.stack(A.inverse_dynamics(arm, q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], ddq[:, 0], ddq[:, 1],
                                         P.model.gravity), axis=-1)
    torque = torque + np.asarray(P.wam.armature) * ddq + np.asarray(P.wam.damping) * dq   # the drives, identified
    v_after = tuple(float(v) for v in v_after)
    notes = []
    if swing.message:
        notes.append(f"{generator}: {swing.message}")
    if brake is None:
        notes.append(f"follow-through: {why}")
    checks, more_notes, tip, elbow = _check(P, plan, q, dq, ddq, torque, n_hit, rate, v_after, seg.jerk_limited,
                                            generator, limits)
    notes += more_notes
    ok = all(ok is not False for _, _, ok in checks.values())
    return Commands(CommandStatus.OK if ok else CommandStatus.CHECK_FAILED, generator, "", rate, t0, ta - t0,
                    q, dq, ddq, torque, n_hit, seg.start, swing, v_after, brake_end, checks, tuple(notes), tip,
                    elbow, time.perf_counter() - t_start, int(P.wam.latency_cycles))


def _check(P, plan, q, dq, ddq, torque, h, rate, velocity_after, jerk_limited, generator, limits: Limits):
    """Every check of a sampled trajectory: (checks, notes, peak tip speed, peak elbow speed)."""
    arm, c, notes = P.arm, {}, []
    c["hit position"] = (float(np.max(np.abs(q[h] - plan.theta))), HIT_POSITION_TOL, None)
    c["hit velocity"] = (float(np.max(np.abs(dq[h] - plan.theta_dot))), HIT_VELOCITY_TOL, None)
    pre, post = slice(0, h + 1), slice(h + 1, None)
    for k in range(2):
        c[f"velocity {k + 1} (swing)"] = (float(np.max(np.abs(dq[pre, k]))), limits.velocity[k], None)
        c[f"velocity {k + 1} (follow-through)"] = (float(np.max(np.abs(dq[post, k]), initial=0.0)),
                                                   max(limits.velocity[k], abs(velocity_after[k])), None)
        c[f"acceleration {k + 1}"] = (float(np.max(np.abs(ddq[:, k]))), limits.acceleration[k], None)
        jerk = np.abs(np.diff(ddq[:, k])) * rate
        c[f"jerk {k + 1} (finite differences)"] = (float(np.max(jerk, initial=0.0)), limits.jerk[k], None)
        c[f"torque {k + 1}"] = (float(np.max(np.abs(torque[:, k]))), limits.torque[k], None)
    (a1, b1), (a2, b2) = arm.theta1_range, P.theta2_limits
    c["Theta_1 (planar)"] = (float(max(a1 - q[:, 0].min(), q[:, 0].max() - b1, 0.0)), 0.0, None)
    c["Theta_2 (planar)"] = (float(max(a2 - q[:, 1].min(), q[:, 1].max() - b2, 0.0)), 0.0, None)
    wam = to_wam(P.wam, q[:, 0], q[:, 1], P.branch)
    for j, (lo, hi) in enumerate(P.wam.ranges):
        c[f"WAM joint {j + 1} range"] = (float(max(lo - wam[:, j].min(), wam[:, j].max() - hi, 0.0)), 0.0, None)
    for name, (value, limit, _) in list(c.items()):
        if name.startswith("hit"):
            ok = value <= limit
        elif limit == 0.0:
            ok = value <= CONSTRAINT_TOL
        else:
            ok = value <= limit * (1.0 + LIMIT_RTOL) + CONSTRAINT_TOL
        c[name] = (value, limit, bool(ok))
    if not jerk_limited:
        # the paper's and TOPP-RA's profiles step their acceleration: jerk is unbounded by
        # construction, so it is reported (ok = None), not checked
        for k in range(2):
            v, lim, _ = c[f"jerk {k + 1} (finite differences)"]
            c[f"jerk {k + 1} (finite differences)"] = (v, lim, None)
        notes.append(f"{generator}: jerk unbounded (the acceleration steps); the jerk rows report the "
                     f"sampled steps and are not held to the jerk limit")
    for k in range(2):
        if abs(velocity_after[k]) > limits.velocity[k]:
            notes.append(f"the impact leaves joint {k + 1} at {velocity_after[k]:.3f} rad/s, beyond Omega "
                         f"{limits.velocity[k]}: braking starts above the velocity limit")
    tip = float(np.hypot(*A.point_velocity(arm, q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], arm.l2 + arm.lb)).max())
    elbow = float(np.hypot(*A.point_velocity(arm, q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], 0.0)).max())
    if max(tip, elbow) > WAM_SAFETY_SPEED:
        notes.append(f"peak bat-tip speed {tip:.2f} m/s (elbow {elbow:.2f} m/s) exceeds the "
                     f"WAM safety module's default {WAM_SAFETY_SPEED} m/s: raise its velocity limit before running this")
    return c, notes, tip, elbow
