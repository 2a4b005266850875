"""The arm in a physics engine: WAM joints 2 and 4 with the bat in MuJoCo (docs/truth.md).

The planner's arm (bat_opt.model.arm, Sec. III-A and III-E) is a rigid two-link chain that moves
exactly as commanded. This module is an arm that does not: an MJCF model of the same chain
(:func:`mjcf`, built from an :class:`bat_opt.model.arm.Arm`: Table I's lengths, masses, centres
of mass, inertias and joint ranges) with the joint damping and the motors' reflected inertia
(armature) the planner leaves out, driven by a controller of the kind the WAM runs
(:class:`Settings`: PD plus inverse-dynamics feed-forward at 500 Hz, torques saturated at the
joint limits, one control cycle of command latency) that tracks the command stream
``bat-opt export`` writes (bat_opt.trajectory.commands.Commands), with the physics at 2 kHz.

:class:`ArmSimulator` runs it; :func:`track` follows one command stream until a time or until a
condition on the arm's state holds, and refines the instant the condition starts to hold by
bisection inside the physics step (MuJoCo re-stepped from the step's start with a shorter step).
:func:`bat_contact` is the condition that the bat's geometry (the segment between MuJoCo's bat
sites) touches an object given by its outline and its pose over time; :func:`hit_state` puts the
two together: the true time, pose and rates of the hit.

docs/truth.md, "The arm in MuJoCo", lists every value and where it comes from.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from bat_opt.errors import InvalidArgument
from bat_opt.extras import require
from bat_opt.model.arm import Arm
from bat_opt.model.constants import GRAVITY
from bat_opt.sim.worlds import (FEEDFORWARDS, WAM_ARMATURE, WAM_DAMPING, WAM_KD, WAM_KP, WAM_PD_LIMIT,  # noqa: F401
                                WAM_VELOCITY_FILTER)

mujoco = require("mujoco", "the MuJoCo arm of the realistic truth ([sim] arm = \"mujoco\" in the world)")

#: the WAM's plant and controller: the world's defaults (bat_opt.sim.worlds, where each value's
#: source is given), the Settings' too
#: Link 1 is given at least this fraction of sigma_1 as its own central inertia (see :func:`mjcf`).
LINK1_MIN_CENTRAL = 0.1
#: Bisection steps that refine a stop inside one physics step (2^-40 of 0.5 ms: 5e-16 s).
STOP_BISECTIONS = 40
#: Directions sampled before the separating direction of the bat and the object is refined.
SEPARATION_SAMPLES = 48
#: Golden-section steps of that refinement (0.618^40 of a sample spacing: 1e-9 rad).
SEPARATION_REFINE = 40



@dataclass(frozen=True)
class Settings:
    """The arm truth's physics and controller (defaults: the realistic WAM of docs/truth.md).

    ``feedforward`` says whose model the inverse dynamics uses: ``"plant"`` MuJoCo's own model of
    the arm (damping and armature included: exact), ``"planner"`` the robot's: the planner's rigid
    Table I arm with its masses and inertias times ``feedforward_scale``, plus the drives'
    armature and damping it identified (``ff_armature``, ``ff_damping``; zeros by default),
    ``"none"`` no feed-forward (PD only). The feed-forward acceleration is the command's mean
    over the coming control cycle, (dq[j+1] - dq[j]) * rate: held for the cycle it changes the
    arm's rate as the command's changes (the sampled ddq[j] held for a cycle would lag the
    acceleration by half a cycle, ~ -dt/2 * theta_dot in position at the hit); at the hit row,
    whose successor holds the post-impact rates, ddq[j].
    """

    physics_rate: float = 2000.0       #: [Hz]; a whole multiple of the control rate
    control_rate: float | None = None  #: [Hz]; None: the command stream's rate (500 Hz)
    damping: tuple[float, float] = WAM_DAMPING      #: viscous joint damping [N m s/rad]
    armature: tuple[float, float] = WAM_ARMATURE    #: reflected rotor inertia [kg m^2]
    kp: tuple[float, float] = WAM_KP               #: [N m/rad]
    kd: tuple[float, float] = WAM_KD               #: [N m s/rad]
    pd_limit: tuple[float, float] | None = WAM_PD_LIMIT   #: |PD torque| limit [N m]; None: none
    torque_limit: tuple[float, float] | None = None  #: |total torque| [N m]; None: the arm's ``torque``
    latency_cycles: int = 1            #: command latency: the setpoint at tick k is row k - latency
    feedforward: str = "planner"       #: "plant" | "planner" | "none"
    feedforward_scale: float = 1.0     #: the "planner" feed-forward's masses and inertias times this
    #: the "planner" feed-forward's drive armature and damping: what the robot identified of its
    #: own drives (the problem's [wam]; zeros: the rigid Table I arm alone)
    ff_armature: tuple[float, float] = (0.0, 0.0)
    ff_damping: tuple[float, float] = (0.0, 0.0)
    #: cut-off of the first-order low-pass on the encoder differences that the PD's rate error
    #: uses [rad/s]; None: MuJoCo's exact joint rates
    velocity_filter: float | None = WAM_VELOCITY_FILTER
    integrator: str = "RK4"            #: MuJoCo's integrator ("RK4", "Euler", "implicitfast", ...)
    bat_radius: float = 0.0            #: the bat as a capsule of this radius about its line [m]

    def __post_init__(self):
        def bad(name, value, want):
            raise InvalidArgument(f"mujoco_arm.Settings.{name} = {value!r}: {want}")
        if not (math.isfinite(self.physics_rate) and self.physics_rate > 0):
            bad("physics_rate", self.physics_rate, "must be a positive rate in Hz")
        if self.control_rate is not None and not (math.isfinite(self.control_rate) and self.control_rate > 0):
            bad("control_rate", self.control_rate, "must be a positive rate in Hz or None")
        for name in ("damping", "armature", "kp", "kd", "ff_armature", "ff_damping"):
            v = getattr(self, name)
            if len(v) != 2 or not all(math.isfinite(x) and x >= 0 for x in v):
                bad(name, v, "must be two finite values >= 0")
        for name in ("pd_limit", "torque_limit"):
            v = getattr(self, name)
            if v is not None and (len(v) != 2 or not all(x > 0 for x in v)):
                bad(name, v, "must be two values > 0 N m, or None")
        if not (isinstance(self.latency_cycles, int) and self.latency_cycles >= 0):
            bad("latency_cycles", self.latency_cycles, "must be a whole number of cycles >= 0")
        if self.feedforward not in FEEDFORWARDS:
            bad("feedforward", self.feedforward, f"must be one of {', '.join(FEEDFORWARDS)}")
        if not (math.isfinite(self.feedforward_scale) and self.feedforward_scale > 0):
            bad("feedforward_scale", self.feedforward_scale, "must be > 0")
        if self.velocity_filter is not None and not self.velocity_filter > 0:
            bad("velocity_filter", self.velocity_filter, "must be > 0 rad/s or None")
        if not self.bat_radius >= 0:
            bad("bat_radius", self.bat_radius, "must be >= 0 m")

    @classmethod
    def ideal(cls, **changes) -> "Settings":
        """The arm the planner assumes: no damping, no armature, no command latency, exact
        feed-forward, exact joint rates (the tracking test's arm); ``changes`` override fields."""
        base = cls(damping=(0.0, 0.0), armature=(0.0, 0.0), latency_cycles=0, feedforward="plant",
                   velocity_filter=None)
        return replace(base, **changes)

    @classmethod
    def realistic(cls, **changes) -> "Settings":
        """The WAM of docs/truth.md (the defaults); ``changes`` override fields."""
        return replace(cls(), **changes)


# --- the model -------------------------------------------------------------------------------

def link1_inertial(arm: Arm) -> tuple[float, float, float]:
    """Link 1 as MuJoCo holds it: (mass [kg], J1 to its centre of mass [m], central inertia
    [kg m^2]).

    Link 1 turns about the fixed J1, so its joint-space dynamics depend only on its inertia about
    J1 (sigma_1) and its first moment (m_1 d_1); its mass alone acts on nothing but J1's reaction.
    When (m_1, d_1, sigma_1) is a rigid body (sigma_1 - m_1 d_1^2 >= LINK1_MIN_CENTRAL sigma_1)
    it is used as it is; otherwise (Table I: sigma_1 = 0.2929 < m_1 d_1^2 = 0.666, a negative
    central inertia) link 1 becomes the rigid body with the same sigma_1 and m_1 d_1 and the
    central inertia LINK1_MIN_CENTRAL sigma_1: d = (1 - LINK1_MIN_CENTRAL) sigma_1 / (m_1 d_1),
    m = m_1 d_1 / d (Table I: 14.35 kg at 0.1355 m), dynamically identical for the chain.
    """
    central = arm.sigma1 - arm.m1 * arm.d1**2
    if central >= LINK1_MIN_CENTRAL * arm.sigma1:
        return arm.m1, arm.d1, central
    first = arm.m1 * arm.d1
    d = (1.0 - LINK1_MIN_CENTRAL) * arm.sigma1 / first
    return first / d, d, LINK1_MIN_CENTRAL * arm.sigma1


def _central(name: str, sigma: float, m: float, d: float) -> float:
    c = sigma - m * d * d
    if not c > 0:
        raise InvalidArgument(f"arm.{name} = {sigma}: about J2 it must exceed m d^2 = {m * d * d:.6g} kg m^2 "
                         f"(the body's central inertia would be {c:.6g})")
    return c


def mjcf(arm: Arm, settings: Settings = Settings(), theta2_range: tuple[float, float] | None = None,
         gravity: float = GRAVITY, scale: float = 1.0) -> str:
    """The MJCF (MuJoCo XML) of the arm and bat, as a string.

    The paper's plane is MuJoCo's x-y plane with gravity ``gravity`` [m/s^2] along -y; both
    hinges turn about z, so qpos = (theta1, theta2) exactly as in (15). Bodies: link 1 from J1
    (:func:`link1_inertial`); link 2 from J2 along its x axis, centre of mass d_2, central
    inertia sigma_2 - m_2 d_2^2; the bat welded to link 2 from a = l_2 to l_2 + l_b (a capsule
    geom of ``settings.bat_radius``, sites ``bat_near`` and ``bat_tip`` at its ends), centre of
    mass d_b, central inertia sigma_b - m_b d_b^2 (0.0032, the paddle's of Sec. V). Joint ranges:
    Theta_1 and ``theta2_range`` (default the standard branch's); damping, armature and the
    torque limits (ctrlrange of two motors) from ``settings``. ``scale`` multiplies every mass
    and inertia (a mismatched model for the feed-forward). Contacts are off: the bat's contact
    with the object is computed from the link poses (:func:`bat_contact`).
    """
    lo2, hi2 = theta2_range if theta2_range is not None else arm.theta2_range
    lo1, hi1 = arm.theta1_range
    m1, d1, c1 = link1_inertial(arm)
    c2 = _central("sigma2", arm.sigma2, arm.m2, arm.d2)
    cb = _central("sigmab", arm.sigmab, arm.mb, arm.db)
    limit = settings.torque_limit or tuple(arm.torque)
    (D1, D2), (A1, A2) = settings.damping, settings.armature
    s = float(scale)
    r = settings.bat_radius
    f = repr  # exact decimal round trip of every float
    return f"""<mujoco model="bat_opt arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{f(1.0 / settings.physics_rate)}" integrator="{settings.integrator}" gravity="0 {f(-gravity)} 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1">
      <joint name="theta1" type="hinge" axis="0 0 1" range="{f(lo1)} {f(hi1)}" damping="{f(D1)}" armature="{f(A1)}"/>
      <inertial pos="{f(d1)} 0 0" mass="{f(m1 * s)}" diaginertia="{f(c1 * s)} {f(c1 * s)} {f(c1 * s)}"/>
      <geom type="capsule" fromto="0 0 0 {f(arm.l1)} 0 0" size="0.02" contype="0" conaffinity="0" mass="0"/>
      <body name="link2" pos="{f(arm.l1)} 0 0">
        <joint name="theta2" type="hinge" axis="0 0 1" range="{f(lo2)} {f(hi2)}" damping="{f(D2)}" armature="{f(A2)}"/>
        <inertial pos="{f(arm.d2)} 0 0" mass="{f(arm.m2 * s)}" diaginertia="{f(c2 * s)} {f(c2 * s)} {f(c2 * s)}"/>
        <site name="elbow" pos="0 0 0"/>
        <geom type="capsule" fromto="0 0 0 {f(arm.l2)} 0 0" size="0.015" contype="0" conaffinity="0" mass="0"/>
        <body name="bat" pos="{f(arm.l2)} 0 0">
          <inertial pos="{f(arm.db - arm.l2)} 0 0" mass="{f(arm.mb * s)}" diaginertia="{f(cb * s)} {f(cb * s)} {f(cb * s)}"/>
          <geom name="bat" type="capsule" fromto="0 0 0 {f(arm.lb)} 0 0" size="{f(max(r, 1e-3))}" contype="0" conaffinity="0" mass="0"/>
          <site name="bat_near" pos="0 0 0"/>
          <site name="bat_tip" pos="{f(arm.lb)} 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="theta1" gear="1" ctrlrange="{f(-limit[0])} {f(limit[0])}"/>
    <motor name="tau2" joint="theta2" gear="1" ctrlrange="{f(-limit[1])} {f(limit[1])}"/>
  </actuator>
</mujoco>
"""


def build_model(arm: Arm, settings: Settings = Settings(), theta2_range=None, gravity: float = GRAVITY,
                scale: float = 1.0) -> mujoco.MjModel:
    """The compiled MuJoCo model of :func:`mjcf` (same arguments)."""
    return mujoco.MjModel.from_xml_string(mjcf(arm, settings, theta2_range, gravity, scale))


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's joint-space mass matrix (armature included) at ``data``'s pose, dense (nv, nv)
    [kg m^2]; ``data`` must have been through mj_forward (or mj_fwdPosition). Works with
    MuJoCo 3 (mj_fullM(m, dst, qM)) and 4 (mj_fullM(m, d, dst))."""
    out = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, out, data.qM)
    else:
        mujoco.mj_fullM(model, data, out)
    return out


# --- the arm's state as MuJoCo has it ----------------------------------------------------------

@dataclass(frozen=True)
class ArmState:
    """The arm at time t [s] (planning time), read from MuJoCo: joint angles [rad] and rates
    [rad/s], and the world positions (x, y) [m] of J2 and of the bat's ends (a = l2 and
    a = l2 + lb) from the sites' poses (MuJoCo's forward kinematics, not bat_opt's)."""

    t: float
    theta: tuple[float, float]
    theta_dot: tuple[float, float]
    elbow: tuple[float, float]
    bat_near: tuple[float, float]
    bat_tip: tuple[float, float]

    def bat_point(self, a: float, lb: float | None = None) -> tuple[float, float]:
        """The point at distance a [m] from J2 on link 2's line (the bat's line), from the
        elbow and the bat's near end."""
        ex, ey = self.elbow
        nx, ny = self.bat_near
        k = math.hypot(nx - ex, ny - ey)
        return ex + (nx - ex) * a / k, ey + (ny - ey) * a / k


def _state(model, data, ids) -> ArmState:
    e, n, tp = (data.site_xpos[i] for i in ids)
    return ArmState(float(data.time), (float(data.qpos[0]), float(data.qpos[1])),
                    (float(data.qvel[0]), float(data.qvel[1])),
                    (float(e[0]), float(e[1])), (float(n[0]), float(n[1])), (float(tp[0]), float(tp[1])))


# --- tracking ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Tracking:
    """What :func:`track` (or :meth:`ArmSimulator.run`) recorded, per control tick (rows k):
    planning time ``t`` [s], the arm's angles ``theta`` [rad] and rates ``theta_dot`` [rad/s] at
    the tick, the setpoints ``q_cmd``, ``dq_cmd`` the controller used, the torque it asked for
    (``torque_demand``) and the torque MuJoCo applied (``torque``, saturated) over the cycle
    [N m]; the state at the end (``final``), whether a stop condition ended the run
    (``stopped``), and the CPU time of the run ``cpu_s`` [s]."""

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    q_cmd: np.ndarray
    dq_cmd: np.ndarray
    torque_demand: np.ndarray
    torque: np.ndarray
    final: ArmState
    stopped: bool
    cpu_s: float
    simulated_s: float

    @property
    def saturated(self) -> np.ndarray:
        """(K, 2) bool: ticks where a joint's demand exceeded its limit."""
        return np.abs(self.torque_demand) > np.abs(self.torque) + 1e-12


class ArmSimulator:
    """The MuJoCo arm and its controller, stepped in planning time.

    ``arm``, ``theta2_range`` (the plan's branch; default standard) and ``gravity`` [m/s^2]
    describe the arm; ``settings`` the physics and controller. :meth:`reset` puts the arm at
    rest (or at a state) at a time, :meth:`follow` gives the controller a command stream (and
    may give it another at any tick: a replan re-targets the arm), :meth:`run` steps until a
    time or a condition. Deterministic: the same calls give the same numbers, bit for bit.
    """

    def __init__(self, arm: Arm, settings: Settings = Settings(), theta2_range=None, gravity: float = GRAVITY):
        self.arm, self.settings = arm, settings
        self.model = build_model(arm, settings, theta2_range, gravity)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        if settings.feedforward == "plant":
            self._ff_model = self.model
        elif settings.feedforward == "planner":
            self._ff_model = build_model(arm, replace(settings, damping=settings.ff_damping,
                                                      armature=settings.ff_armature),
                                         theta2_range, gravity, settings.feedforward_scale)
        else:
            self._ff_model = None
        self._ff_data = mujoco.MjData(self._ff_model) if self._ff_model is not None else None
        self._sites = tuple(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n)
                            for n in ("elbow", "bat_near", "bat_tip"))
        self.limit = np.array(settings.torque_limit or arm.torque, dtype=float)
        self.commands = None
        self.reset((0.0, 0.0))

    # -- state
    def reset(self, theta, theta_dot=(0.0, 0.0), t: float = 0.0):
        """Put the arm at angles ``theta`` [rad] with rates ``theta_dot`` [rad/s] at planning time
        ``t`` [s]; the controller's next tick is at t, its filter starts at this state."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = theta
        self.data.qvel[:] = theta_dot
        self.data.time = float(t)
        mujoco.mj_forward(self.model, self.data)
        self._q_prev = np.array(theta, dtype=float)
        self._v_filt = np.array(theta_dot, dtype=float)
        self._next_tick = float(t)
        self._k = 0

    def state(self) -> ArmState:
        """The arm now (:class:`ArmState`)."""
        mujoco.mj_kinematics(self.model, self.data)
        return _state(self.model, self.data, self._sites)

    def change_velocity(self, delta):
        """Add ``delta`` [rad/s] to the joint rates now (an impulse on the arm, e.g. the impact's
        qdot+ - qdot- of bat_opt.model.arm.joint_velocity_after)."""
        self.data.qvel[:] += np.asarray(delta, dtype=float)

    # -- commands
    def follow(self, commands):
        """Track ``commands`` from the next tick on: anything with ``t0`` (planning time of row 0
        [s]), ``rate`` [Hz], ``q``, ``dq``, ``ddq`` ((N, 2) arrays) and ``hit_index`` (a
        bat_opt.trajectory.commands.Commands). The setpoint at tick time t is the row nearest
        to t - latency; before row 0 row 0, after the last row the last row. A stream whose
        ``lead_cycles`` is L was sent L cycles ahead of its rows' times (the robot compensating the
        latency it identified): row j arrives at t0 + j / rate - L / rate."""
        if not getattr(commands, "made", True):
            raise InvalidArgument(f"the command stream has no trajectory ({getattr(commands, 'reason', '')})")
        rate = float(commands.rate)
        control = float(self.settings.control_rate or rate)
        n_sub = self.settings.physics_rate / control
        if abs(n_sub - round(n_sub)) > 1e-9 or round(n_sub) < 1:
            raise InvalidArgument(f"physics_rate {self.settings.physics_rate} Hz is not a whole multiple of the "
                             f"control rate {control} Hz")
        self._n_sub, self._dt = int(round(n_sub)), 1.0 / control
        self.commands = commands
        self._c = (float(commands.t0) - int(getattr(commands, "lead_cycles", 0)) / rate, rate, np.asarray(commands.q, float), np.asarray(commands.dq, float),
                   np.asarray(commands.ddq, float), int(getattr(commands, "hit_index", -1)))

    def _setpoint(self, t):
        t0, rate, q, dq, ddq, hit = self._c
        n = len(q)
        j = int(math.floor((t - self.settings.latency_cycles * self._dt - t0) * rate + 0.5))
        j = min(max(j, 0), n - 1)
        if j == hit or j == n - 1:
            a = ddq[j]
        else:
            a = (dq[j + 1] - dq[j]) * rate
        return q[j], dq[j], a

    def _control(self):
        """One controller tick: measure, read the setpoint, compute and apply the torques."""
        S, d = self.settings, self.data
        q = d.qpos.copy()
        if S.velocity_filter is None:
            v = d.qvel.copy()
        else:
            raw = (q - self._q_prev) / self._dt if self._k > 0 else self._v_filt
            self._v_filt = self._v_filt + (1.0 - math.exp(-S.velocity_filter * self._dt)) * (raw - self._v_filt)
            v = self._v_filt
        self._q_prev = q
        qc, dqc, ac = self._setpoint(float(d.time))
        pd = np.asarray(S.kp) * (qc - q) + np.asarray(S.kd) * (dqc - v)
        if S.pd_limit is not None:
            pd = np.clip(pd, -np.asarray(S.pd_limit), S.pd_limit)
        ff = np.zeros(2)
        if self._ff_model is not None:
            f = self._ff_data
            f.qpos[:], f.qvel[:], f.qacc[:] = qc, dqc, ac
            mujoco.mj_inverse(self._ff_model, f)
            ff = f.qfrc_inverse.copy()
        demand = ff + pd
        d.ctrl[:] = np.clip(demand, -self.limit, self.limit)
        self._k += 1
        return q, v, qc, dqc, demand

    def _substep_to(self, tau: float):
        """The arm tau [s] into the current physics step, in the scratch data (MuJoCo re-stepped
        from the step's start with step length tau; the controls are held over the step)."""
        m, s = self.model, self._scratch
        mujoco.mj_copyData(s, m, self._start)
        h = m.opt.timestep
        m.opt.timestep = tau
        try:
            mujoco.mj_step(m, s)
        finally:
            m.opt.timestep = h
        mujoco.mj_kinematics(m, s)
        return _state(m, s, self._sites), s

    def run(self, until: float, stop_when: Callable[[ArmState], bool] | None = None) -> Tracking:
        """Step until planning time ``until`` [s] or until ``stop_when(state)`` holds.

        ``stop_when`` is evaluated on the :class:`ArmState` after every physics step; when it
        first holds, the instant inside that step is refined by bisection (STOP_BISECTIONS
        halvings; the condition must switch once inside a 0.5 ms step) and the arm is left in
        the state at that instant. Returns the :class:`Tracking` of this run.
        """
        if self.commands is None:
            raise ValueError("no command stream: call follow(commands) first")
        cpu0, t_start = time.process_time(), float(self.data.time)
        m, d = self.model, self.data
        self._start = mujoco.MjData(m)
        rows = {k: [] for k in ("t", "theta", "theta_dot", "q_cmd", "dq_cmd", "demand", "torque")}
        stopped = False
        if stop_when is not None and stop_when(self.state()):
            return self._tracking(rows, True, cpu0, t_start)
        h = m.opt.timestep
        eps = 1e-9 * h
        while d.time < until - eps and not stopped:
            t_tick = float(d.time)
            q, v, qc, dqc, demand = self._control()
            for key, val in (("t", t_tick), ("theta", q), ("theta_dot", d.qvel.copy()), ("q_cmd", qc),
                             ("dq_cmd", dqc), ("demand", demand), ("torque", d.ctrl.copy())):
                rows[key].append(val)
            for _ in range(self._n_sub):
                if d.time >= until - eps:
                    break
                if stop_when is not None:
                    mujoco.mj_copyData(self._start, m, d)
                mujoco.mj_step(m, d)
                if stop_when is None:
                    continue
                if stop_when(self.state()):
                    lo, hi = 0.0, h
                    for _ in range(STOP_BISECTIONS):
                        mid = 0.5 * (lo + hi)
                        if stop_when(self._substep_to(mid)[0]):
                            hi = mid
                        else:
                            lo = mid
                    _, s = self._substep_to(hi)
                    mujoco.mj_copyData(d, m, s)
                    d.time = float(self._start.time) + hi
                    stopped = True
                    break
        return self._tracking(rows, stopped, cpu0, t_start)

    def _tracking(self, rows, stopped, cpu0, t_start) -> Tracking:
        def arr(key, shape):
            return np.array(rows[key], dtype=float).reshape(shape)
        n = len(rows["t"])
        return Tracking(arr("t", (n,)), arr("theta", (n, 2)), arr("theta_dot", (n, 2)), arr("q_cmd", (n, 2)),
                        arr("dq_cmd", (n, 2)), arr("demand", (n, 2)), arr("torque", (n, 2)), self.state(), stopped,
                        time.process_time() - cpu0, float(self.data.time) - t_start)


def track(arm: Arm, commands, settings: Settings = Settings(), until: float | None = None,
          stop_when: Callable[[ArmState], bool] | None = None, theta2_range=None,
          gravity: float = GRAVITY) -> Tracking:
    """Track one command stream from its first row: the arm starts at rest in row 0's state at
    planning time ``commands.t0`` and runs until ``until`` [s] (default: the stream's last row)
    or until ``stop_when`` holds (:meth:`ArmSimulator.run`)."""
    sim = ArmSimulator(arm, settings, theta2_range, gravity)
    sim.reset(np.asarray(commands.q[0], float), np.asarray(commands.dq[0], float), float(commands.t0))
    sim.follow(commands)
    end = float(commands.t0 + commands.t[-1]) if until is None else float(until)
    return sim.run(end, stop_when)


# --- the bat's contact with an object ---------------------------------------------------------

@dataclass(frozen=True)
class Separation:
    """How far the bat (the segment between MuJoCo's bat sites, a capsule of ``radius``) is from
    the object: ``distance`` [m] (> 0 apart, 0 touching, < 0 minus the depth of the overlap
    along ``normal``), the unit ``normal`` (nx, ny) pointing from the bat into the object (the
    contact's inward normal, docs/model.md sec. 1), the object's boundary point ``point`` (x, y)
    [m] extreme along -normal, and its distance ``a`` [m] from J2 along the bat's line."""

    distance: float
    normal: tuple[float, float]
    point: tuple[float, float]
    a: float


def separation(state: ArmState, centre, angle: float, shape, radius: float = 0.0) -> Separation:
    """The bat's :class:`Separation` from a convex object with outline ``shape`` (a
    bat_opt.model.shapes shape: ``support`` and ``bounding_radius``) whose centre of mass is at
    ``centre`` (x, y) [m], turned by ``angle`` [rad].

    By the separating-axis theorem for convex sets, distance = max over unit u of
    (min over the object of u.x - max over the bat of u.x) - radius, and the maximiser is the
    normal. The object's minimum along u is its support point (``shape.support(angle, u)``),
    the bat's maximum one of its two ends. The maximum is found over SEPARATION_SAMPLES
    directions plus the bat's two face normals, refined by golden section around the best.
    """
    cx, cy = float(centre[0]), float(centre[1])
    (ex, ey), (ax, ay), (bx, by) = state.elbow, state.bat_near, state.bat_tip

    def f(ux, uy):
        rx, ry = shape.support(angle, ux, uy)
        lo = ux * (cx + np.asarray(rx)) + uy * (cy + np.asarray(ry))
        return lo - np.maximum(ux * ax + uy * ay, ux * bx + uy * by)

    lx, ly = bx - ax, by - ay
    k = math.hypot(lx, ly)
    face = math.atan2(lx / k, -ly / k)          # the angle of n = l_perp = (-ly, lx)
    psi = np.concatenate([np.linspace(-math.pi, math.pi, SEPARATION_SAMPLES, endpoint=False), [face, face + math.pi]])
    vals = f(np.cos(psi), np.sin(psi))
    i = int(np.argmax(vals))
    best, best_psi = float(vals[i]), float(psi[i])
    step = 2 * math.pi / SEPARATION_SAMPLES
    lo, hi = best_psi - step, best_psi + step
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = float(f(math.cos(x1), math.sin(x1))), float(f(math.cos(x2), math.sin(x2)))
    for _ in range(SEPARATION_REFINE):
        if f1 >= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = float(f(math.cos(x1), math.sin(x1)))
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = float(f(math.cos(x2), math.sin(x2)))
    for val, p in ((f1, x1), (f2, x2)):
        if val > best:
            best, best_psi = val, p
    ux, uy = math.cos(best_psi), math.sin(best_psi)
    rx, ry = (float(v) for v in shape.support(angle, ux, uy))
    px, py = cx + rx, cy + ry
    a = ((px - ex) * lx + (py - ey) * ly) / k
    return Separation(best - radius, (ux, uy), (px, py), a)


@dataclass(frozen=True)
class BatContact:
    """A stop condition for :meth:`ArmSimulator.run`: true once the bat touches the object.

    ``pose(t)`` gives the object's (x, y, angle) [m, m, rad] at planning time t [s] (for a
    bat_opt flight: ``lambda t: flight.at(t)[0], flight.at(t)[1], flight.at(t)[4]``); ``shape``
    its outline; ``radius`` [m] the bat's. Far from the bat (the bounding circle clear of the
    bat's segment) the answer is false without the full :func:`separation`.
    """

    pose: Callable
    shape: object
    radius: float = 0.0

    def separation(self, state: ArmState) -> Separation:
        """The bat's :class:`Separation` from the object at the state's time."""
        x, y, angle = (float(v) for v in self.pose(state.t))
        return separation(state, (x, y), angle, self.shape, self.radius)

    def __call__(self, state: ArmState) -> bool:
        """True if the bat touches or cuts the object at the state's time (separation <= 0 m)."""
        x, y, angle = (float(v) for v in self.pose(state.t))
        (ax, ay), (bx, by) = state.bat_near, state.bat_tip
        lx, ly = bx - ax, by - ay
        s = min(max(((x - ax) * lx + (y - ay) * ly) / (lx * lx + ly * ly), 0.0), 1.0)
        if math.hypot(x - ax - s * lx, y - ay - s * ly) > self.shape.bounding_radius + self.radius:
            return False
        return separation(state, (x, y), angle, self.shape, self.radius).distance <= 0.0


def bat_contact(flight, shape, radius: float = 0.0) -> BatContact:
    """:class:`BatContact` for an object flying along a bat_opt flight (``at(t)`` gives
    (x, y, vx, vy, angle, omega)) with outline ``shape``."""
    def pose(t):
        x, y, _, _, angle, _ = flight.at(t)
        return x, y, angle
    return BatContact(pose, shape, radius)


@dataclass(frozen=True)
class Hit:
    """The true hit (:func:`hit_state`): whether the bat touched the object before ``until``
    (``touched``), the instant ``t_hit`` [s] (planning time), the arm's ``theta`` [rad] and
    ``theta_dot`` [rad/s] there (MuJoCo's state at the first touch), the contact
    (:class:`Separation` at that instant: normal, point, a) and the whole :class:`Tracking`."""

    touched: bool
    t_hit: float
    theta: tuple[float, float]
    theta_dot: tuple[float, float]
    contact: Separation | None
    tracking: Tracking = field(repr=False)


def hit_state(arm: Arm, commands, flight, shape, settings: Settings = Settings(), until: float | None = None,
              theta2_range=None, gravity: float = GRAVITY) -> Hit:
    """Track ``commands`` (:func:`track`) until the bat first touches the object flying along
    ``flight`` with outline ``shape`` (:func:`bat_contact`), or until ``until`` [s] (default
    the stream's last row): the :class:`Hit` at that instant, or ``touched = False``."""
    contact = bat_contact(flight, shape, settings.bat_radius)
    tr = track(arm, commands, settings, until, contact, theta2_range, gravity)
    f = tr.final
    if not tr.stopped:
        return Hit(False, math.nan, f.theta, f.theta_dot, None, tr)
    return Hit(True, f.t, f.theta, f.theta_dot, contact.separation(f), tr)
