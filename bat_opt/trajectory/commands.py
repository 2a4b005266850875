"""Joint commands for the WAM: the swing to the hit state, the follow-through to rest, checks.

A plan says where the arm must be, and how fast, at the hit. This module turns it into a
trajectory sampled at the WAM's control rate (500 Hz):

- swing generators, chosen by name (:data:`GENERATORS`): ``ruckig`` (jerk-limited, default),
  ``paper`` (the paper's constant acceleration for tau_k, then cruise, (27): unbounded jerk) and
  ``toppra`` (time-optimal along a joint-space path under velocity, acceleration and torque
  limits);
- the follow-through: the impact changes the joint rates (rigid model, bat_opt.arm
  .joint_velocity_after); a Ruckig velocity-interface trajectory brakes them to zero;
- checks: the hit state at the hit tick, velocity, acceleration, jerk (finite differences),
  torque (inverse dynamics, the model of the impact) and joint ranges at every sample, the
  peak speeds of the elbow and the bat's tip.

Every generator returns a :class:`Segment` (or a failed :class:`SwingResult`), a trajectory piece
that can be sampled at any times.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from bat_opt.model import arm as A
from bat_opt.model.constants import CONSTRAINT_TOL
from bat_opt.plan import Plan
from bat_opt.verify import resimulate

#: a sampled limit may be exceeded by this fraction (float round-off in the generators)
LIMIT_RTOL = 1e-6
#: the hit state at the hit tick: position [rad] and rate [rad/s] (issue acceptance)
HIT_POSITION_TOL = 1e-4
HIT_VELOCITY_TOL = 1e-3
#: the WAM's safety module faults at this Cartesian speed of the elbow or end point by default
WAM_SAFETY_SPEED = 1.0


@dataclass(frozen=True)
class Limits:
    """Per planar joint: |v|, |a|, |j| and |torque| limits (from bat_opt.arm.Arm)."""

    velocity: tuple[float, float]
    acceleration: tuple[float, float]
    jerk: tuple[float, float]
    torque: tuple[float, float]

    @classmethod
    def of(cls, arm: A.Arm) -> "Limits":
        return cls(tuple(arm.omega), tuple(arm.phi), tuple(arm.jerk), tuple(arm.torque))


class Segment:
    """A trajectory piece on [start, start + duration] in planning time (t = 0: planning starts)."""

    name = "segment"
    jerk_limited = True

    def __init__(self, start: float, duration: float):
        self.start, self.duration = float(start), float(duration)

    @property
    def end(self) -> float:
        return self.start + self.duration

    def sample(self, t):
        """(q, dq, ddq), each (len(t), 2), at planning times t inside the segment."""
        raise NotImplementedError


class RuckigSegment(Segment):
    def __init__(self, start, trajectory, name="ruckig"):
        super().__init__(start, trajectory.duration)
        self._traj, self.name = trajectory, name

    def sample(self, t):
        out = np.empty((3, len(t), 2))
        for k, tk in enumerate(np.clip(np.asarray(t) - self.start, 0.0, self.duration)):
            p, v, a = self._traj.at_time(float(tk))
            out[0, k], out[1, k], out[2, k] = p, v, a
        return out[0], out[1], out[2]


class PaperSegment(Segment):
    """Sec. III-D: joint k accelerates at theta_k_dot / tau_k for tau_k, then cruises until the hit."""

    name = "paper"
    jerk_limited = False

    def __init__(self, t_hit, q0, theta_dot, tau, tau_k):
        super().__init__(t_hit - tau, tau)
        self.q0, self.v, self.tau_k = np.asarray(q0, float), np.asarray(theta_dot, float), np.asarray(tau_k, float)

    def sample(self, t):
        s = np.clip(np.asarray(t, float) - self.start, 0.0, self.duration)[:, None]
        acc = self.v / self.tau_k
        ramp = s < self.tau_k
        q = np.where(ramp, self.q0 + 0.5 * acc * s * s, self.q0 + 0.5 * self.v * self.tau_k + self.v * (s - self.tau_k))
        dq = np.where(ramp, acc * s, self.v)
        ddq = np.where(ramp, acc + 0.0 * s, 0.0 * s)
        return q, dq, ddq


@dataclass
class SwingResult:
    ok: bool
    generator: str
    message: str = ""
    segment: Segment | None = None
    time_optimal: float = math.nan   #: the generator's shortest swing [s]
    budget: float = math.nan         #: the longest swing (30) allows, t_hit - tau_p [s]


def _ruckig_input(q0, v0, a0, limits: Limits, interface="position", target=None):
    from ruckig import ControlInterface, InputParameter

    inp = InputParameter(2)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(q0), list(v0), list(a0)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(limits.velocity), list(limits.acceleration), list(limits.jerk)
    if interface == "velocity":
        from ruckig import Synchronization

        inp.control_interface = ControlInterface.Velocity
        inp.target_velocity, inp.target_acceleration = [0.0, 0.0], [0.0, 0.0]
        # each joint brakes as fast as it can: time-synchronised braking would stretch the
        # faster joint's brake and carry it further than braking_distance says
        inp.synchronization = Synchronization.No
    else:
        (qt, vt) = target
        inp.target_position, inp.target_velocity, inp.target_acceleration = list(qt), list(vt), [0.0, 0.0]
    return inp


def _ruckig_calculate(inp):
    from ruckig import Result, Ruckig, RuckigError, Trajectory

    traj = Trajectory(2)
    try:
        result = Ruckig(2).calculate(inp, traj)
    except RuckigError as e:
        return None, f"Ruckig rejected the input: {e}"
    if result not in (Result.Working, Result.Finished):
        return None, f"Ruckig: {result}"
    return traj, ""


def ruckig_swing(problem, plan: Plan, limits: Limits) -> SwingResult:
    """From rest at the initial pose to (theta, theta_dot, zero acceleration), jerk-limited,
    arriving exactly at the hit time. The time-optimal duration D must fit the budget
    t_hit - tau_p; Ruckig is then asked for exactly the budget (the gentlest swing that arrives
    on time: it starts the moment planning ends) and its returned duration is checked."""
    q0 = problem.task.initial_pose
    budget = plan.t_hit - problem.task.planning_latency
    inp = _ruckig_input(q0, (0.0, 0.0), (0.0, 0.0), limits, target=(plan.theta, plan.theta_dot))
    traj, why = _ruckig_calculate(inp)
    if traj is None:
        return SwingResult(False, "ruckig", why, budget=budget)
    D = traj.duration
    # plans on the edge of (30) (every minimum-energy plan of an NLP) meet it to the solver's
    # tolerance, so a swing that is longer by less than CONSTRAINT_TOL seconds still fits
    if D > budget + CONSTRAINT_TOL:
        return SwingResult(False, "ruckig", f"the time-optimal jerk-limited swing takes {D:.6f} s, "
                           f"longer than the {budget:.6f} s the hit time leaves (t_hit - tau_p); plan with "
                           f"[model] swing = \"jerk-limited\" (or --swing-model jerk-limited) to leave room "
                           f"for the jerk ramps", time_optimal=D, budget=budget)
    want = max(budget, D)
    inp.minimum_duration = want
    traj2, why = _ruckig_calculate(inp)
    if traj2 is None or abs(traj2.duration - want) > 1e-9:
        # Ruckig returned another duration (PAPER-NOTES: it can, silently): fall back to the
        # time-optimal swing, started so that it ends at the hit
        return SwingResult(True, "ruckig", f"minimum_duration {want:.4f} s not honoured "
                           f"({why or traj2.duration}); time-optimal swing started late",
                           RuckigSegment(plan.t_hit - D, traj), D, budget)
    return SwingResult(True, "ruckig", "", RuckigSegment(plan.t_hit - want, traj2), D, budget)


def paper_swing(problem, plan: Plan, limits: Limits) -> SwingResult:
    """The paper's profile from the plan's tau, tau1, tau2 (27); its jerk is unbounded."""
    budget = plan.t_hit - problem.task.planning_latency
    if not all(math.isfinite(v) and v > 0 for v in (plan.tau, plan.tau1, plan.tau2)):
        return SwingResult(False, "paper", "the plan has no valid tau, tau1, tau2", budget=budget)
    seg = PaperSegment(plan.t_hit, problem.task.initial_pose, plan.theta_dot, plan.tau, (plan.tau1, plan.tau2))
    return SwingResult(True, "paper", "", seg, plan.tau, budget)


def toppra_swing(problem, plan: Plan, limits: Limits) -> SwingResult:
    from bat_opt.trajectory.toppra_swing import toppra_swing as generate

    return generate(problem, plan, limits)


GENERATORS = {"ruckig": ruckig_swing, "paper": paper_swing, "toppra": toppra_swing}


def follow_through(problem, plan: Plan, limits: Limits):
    """After the impact: (post-impact joint rates, braking Segment or None, message)."""
    P = problem
    sim = resimulate(P, plan.t_hit, plan.theta, plan.theta_dot)
    v_after = A.joint_velocity_after(P.arm, *plan.theta, *plan.theta_dot, sim.a, *sim.contact_normal, sim.impulse)
    inp = _ruckig_input(plan.theta, v_after, (0.0, 0.0), limits, interface="velocity")
    traj, why = _ruckig_calculate(inp)
    if traj is None:
        return v_after, None, why
    return v_after, RuckigSegment(plan.t_hit, traj, name="follow-through"), ""


def braking_end(arm: A.Arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, impulse):
    """Where each joint comes to rest after the impact (numpy or CasADi): the post-impact rates
    of bat_opt.arm.joint_velocity_after, braked time-optimally under Phi and the jerk limits.
    Returns ((theta1_end, theta2_end), (theta1_dot+, theta2_dot+))."""
    from bat_opt.model.backend import ops

    v = A.joint_velocity_after(arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, impulse)
    ends = []
    for q, vk, acc, jerk in zip((theta1, theta2), v, arm.phi, arm.jerk):
        speed = ops(vk).sqrt(vk * vk + 1e-18)
        ends.append(q + vk / speed * braking_distance(speed, acc, jerk))
    return tuple(ends), v


def braking_distance(v0, a, j):
    """Distance to stop from rate v0 at zero acceleration, time-optimal under |a| and |j| (the
    profile of a Ruckig velocity-interface brake): v0^2 / 2a + v0 a / 2j when v0 >= a^2 / j, else
    v0^(3/2) / sqrt(j) (no constant-deceleration phase); continuous and C1 in v0 >= 0."""
    from bat_opt.model.backend import ops

    o = ops(v0)
    return o.where(v0 >= a * a / j, v0 * v0 / (2.0 * a) + v0 * a / (2.0 * j), v0 * o.sqrt(o.fmax(v0, 0.0) / j))


@dataclass
class Commands:
    """The sampled trajectory of one plan: rest, swing, hit, follow-through, rest."""

    generator: str
    rate: float
    t0: float                 #: planning time of the first row (the file's t = 0) [s]
    t: np.ndarray             #: file time of each row [s]
    q: np.ndarray             #: planar joint angles (N, 2) [rad]
    dq: np.ndarray            #: (N, 2) [rad/s]
    ddq: np.ndarray           #: (N, 2) [rad/s^2]
    torque: np.ndarray        #: (N, 2) [N m], inverse dynamics
    hit_index: int            #: the row at the hit (pre-impact values)
    swing_start: float        #: planning time [s]
    swing: SwingResult = None
    velocity_after: tuple = (math.nan, math.nan)
    brake_end: float = math.nan
    checks: dict = field(default_factory=dict)    #: name -> (value, limit, ok)
    notes: list = field(default_factory=list)
    peak_tip_speed: float = math.nan
    peak_elbow_speed: float = math.nan
    time_s: float = math.nan

    @property
    def t_hit(self) -> float:
        return float(self.t[self.hit_index])

    @property
    def ok(self) -> bool:
        """Every check passed (checks with ok = None are reported only)."""
        return all(ok is not False for _, _, ok in self.checks.values())

    def failed(self) -> dict:
        return {k: v for k, v in self.checks.items() if v[2] is False}


def build_commands(problem, plan: Plan, generator: str = "ruckig", rate: float | None = None,
                   tail: float = 0.1) -> Commands | SwingResult:
    """Sample rest, swing, hit and follow-through at ``rate`` Hz and check every limit.

    The file's t = 0 is placed so that the hit falls on a control tick (t0 = t_hit minus whole
    cycles, in [0, 1/rate) after planning starts): the row at the hit holds the hit state
    exactly instead of a value interpolated across the impact's velocity jump. Returns a failed
    SwingResult if the generator cannot make the swing.
    """
    t_start = time.perf_counter()
    P, arm = problem, problem.arm
    rate = float(rate or P.wam.rate)
    if generator not in GENERATORS:
        raise ValueError(f"generator {generator!r}: expected one of {', '.join(GENERATORS)}")
    if not plan.ok:
        return SwingResult(False, generator, f"the plan has no hit: {plan.reason}")
    limits = Limits.of(arm)
    swing = GENERATORS[generator](P, plan, limits)
    if not swing.ok:
        return swing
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
    cmd = Commands(generator, rate, t0, ta - t0, q, dq, ddq, torque, n_hit, seg.start, swing,
                   tuple(float(v) for v in v_after), brake_end)
    if swing.message:
        cmd.notes.append(f"{generator}: {swing.message}")
    if brake is None:
        cmd.notes.append(f"follow-through: {why}")
    _check(P, plan, cmd, limits)
    cmd.time_s = time.perf_counter() - t_start
    return cmd


def _check(P, plan, cmd: Commands, limits: Limits):
    arm, c = P.arm, cmd.checks
    h = cmd.hit_index
    c["hit position"] = (float(np.max(np.abs(cmd.q[h] - plan.theta))), HIT_POSITION_TOL, None)
    c["hit velocity"] = (float(np.max(np.abs(cmd.dq[h] - plan.theta_dot))), HIT_VELOCITY_TOL, None)
    pre, post = slice(0, h + 1), slice(h + 1, None)
    for k in range(2):
        c[f"velocity {k + 1} (swing)"] = (float(np.max(np.abs(cmd.dq[pre, k]))), limits.velocity[k], None)
        c[f"velocity {k + 1} (follow-through)"] = (float(np.max(np.abs(cmd.dq[post, k]), initial=0.0)),
                                                   max(limits.velocity[k], abs(cmd.velocity_after[k])), None)
        c[f"acceleration {k + 1}"] = (float(np.max(np.abs(cmd.ddq[:, k]))), limits.acceleration[k], None)
        jerk = np.abs(np.diff(cmd.ddq[:, k])) * cmd.rate
        c[f"jerk {k + 1} (finite differences)"] = (float(np.max(jerk, initial=0.0)), limits.jerk[k], None)
        c[f"torque {k + 1}"] = (float(np.max(np.abs(cmd.torque[:, k]))), limits.torque[k], None)
    (a1, b1), (a2, b2) = arm.theta1_range, P.theta2_limits
    c["Theta_1 (planar)"] = (float(max(a1 - cmd.q[:, 0].min(), cmd.q[:, 0].max() - b1, 0.0)), 0.0, None)
    c["Theta_2 (planar)"] = (float(max(a2 - cmd.q[:, 1].min(), cmd.q[:, 1].max() - b2, 0.0)), 0.0, None)
    wam = P.wam.to_wam(cmd.q[:, 0], cmd.q[:, 1], P.branch)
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
    if not cmd.swing.segment.jerk_limited:
        # the paper's and TOPP-RA's profiles step their acceleration: jerk is unbounded by
        # construction, so it is reported (ok = None), not checked
        for k in range(2):
            v, lim, _ = c[f"jerk {k + 1} (finite differences)"]
            c[f"jerk {k + 1} (finite differences)"] = (v, lim, None)
        cmd.notes.append(f"{cmd.generator}: jerk unbounded (the acceleration steps); the jerk rows report the "
                         f"sampled steps and are not held to the jerk limit")
    for k in range(2):
        if abs(cmd.velocity_after[k]) > limits.velocity[k]:
            cmd.notes.append(f"the impact leaves joint {k + 1} at {cmd.velocity_after[k]:.3f} rad/s, beyond Omega "
                             f"{limits.velocity[k]}: braking starts above the velocity limit")
    tip = np.hypot(*A.point_velocity(arm, cmd.q[:, 0], cmd.q[:, 1], cmd.dq[:, 0], cmd.dq[:, 1], arm.l2 + arm.lb))
    elbow = np.hypot(*A.point_velocity(arm, cmd.q[:, 0], cmd.q[:, 1], cmd.dq[:, 0], cmd.dq[:, 1], 0.0))
    cmd.peak_tip_speed, cmd.peak_elbow_speed = float(tip.max()), float(elbow.max())
    if max(cmd.peak_tip_speed, cmd.peak_elbow_speed) > WAM_SAFETY_SPEED:
        cmd.notes.append(f"peak bat-tip speed {cmd.peak_tip_speed:.2f} m/s (elbow {cmd.peak_elbow_speed:.2f} m/s) exceeds the "
                         f"WAM safety module's default {WAM_SAFETY_SPEED} m/s: raise its velocity limit before running this")
