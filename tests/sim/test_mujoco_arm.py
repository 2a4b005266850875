"""The arm in MuJoCo (bat_opt.sim.mujoco_arm, issue 12's first truth).

The MuJoCo model is checked against bat_opt's own model of the arm, which does not use MuJoCo:
the mass matrix against arm.mass_matrix, gravity against finite differences of
arm.potential_energy, the bat's line against arm.bat_point. The controller is checked against
closed-form consequences of its law (the command latency shifts the arm by theta_dot times the
delay; an unmodelled viscous damping D leaves the quasi-static lag D theta_dot / kp), the hit
against the plan it tracks (issue 12: 1e-3 rad, 1e-2 rad/s), and the contact geometry against a
brute-force distance between the bat segment and a densely sampled outline.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from bat_opt.model import arm as A
from bat_opt.model.arm import Arm
from bat_opt.model.constants import CONTACT_TOL
from bat_opt.model.shapes import SHAPES
from bat_opt.planners import get_planner
from bat_opt.problem import default_problem, load_problem
from bat_opt.sim import mujoco_arm as M
from bat_opt.trajectory.commands import build_commands

from conftest import ARM, EXAMPLES, ROOT

G = 9.81
#: libbarrett's joint-position PID for a 4-DOF WAM (config/wam4.conf), joints 2 and 4, as written
#: there (kp [N m/rad], kd [N m s/rad], control_signal_limit [N m]): the references use these,
#: not the module's constants, so a gain mistyped in the module is a difference
WRITTEN = dict(kp=(2500.0, 500.0), kd=(20.0, 2.5), pd_limit=(20.0, 15.0))
#: the drives' viscous friction at the joints from Barrett's motor data: 7.549e-5 N m/rpm at the
#: rotor times the gear ratio squared (28.25 on joint 2, driven by two motors; 18 on joint 4)
DATASHEET_DAMPING = (2 * 7.549e-5 * 60 / (2 * math.pi) * 28.25 ** 2, 7.549e-5 * 60 / (2 * math.pi) * 18.0 ** 2)


def _poses(n, seed):
    rng = np.random.default_rng(seed)
    lo1, hi1 = ARM.theta1_range
    lo2, hi2 = ARM.theta2_range
    return np.column_stack([rng.uniform(lo1, hi1, n), rng.uniform(lo2, hi2, n)])


def _data(model, q, v=(0.0, 0.0)):
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(model, d)
    return d


# --- the model against bat_opt's model --------------------------------------------------------

@pytest.mark.parametrize("armature", [(0.0, 0.0), M.WAM_ARMATURE])
def test_mass_matrix_is_the_rigid_model(armature):
    """MuJoCo's joint-space mass matrix (mj_fullM) equals arm.mass_matrix(..., "rigid") plus the
    armature on the diagonal, to 1e-9 kg m^2, at 50 random poses. Bug caught: a body's inertia
    given about the joint where MuJoCo wants it about the centre of mass (sigma instead of
    sigma - m d^2), link 1's equivalent body with the wrong first moment or inertia, the bat
    body placed from J2 instead of from the bat's near end, the armature on the wrong joint."""
    model = M.build_model(ARM, M.Settings(armature=armature))
    for q in _poses(50, 1):
        d = _data(model, q)
        full = M.full_mass_matrix(model, d)
        M11, M12, M22 = A.mass_matrix(ARM, q[1], "rigid")
        ref = np.array([[M11, M12], [M12, M22]]) + np.diag(armature)
        np.testing.assert_allclose(full, ref, rtol=0, atol=1e-9)


def test_gravity_and_velocity_torques_are_the_model_s():
    """At 50 random poses and rates: MuJoCo's bias force at rest equals dU/dq by central finite
    differences of arm.potential_energy (1e-7 N m), and with velocity it adds the Coriolis and
    centrifugal torques of arm.inverse_dynamics (1e-9 N m). Bug caught: gravity along the
    wrong axis or with the wrong sign, the default 9.81 where the problem's gravity was asked
    for, a centre of mass on the wrong side of its joint (same inertia about the joint, opposite
    gravity torque)."""
    g = 9.8
    model = M.build_model(ARM, M.Settings(), gravity=g)
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in _poses(50, 3):
        grad = [(A.potential_energy(ARM, *(q + h * e), g) - A.potential_energy(ARM, *(q - h * e), g)) / (2 * h)
                for e in np.eye(2)]
        d = _data(model, q)
        np.testing.assert_allclose(d.qfrc_bias, grad, rtol=0, atol=1e-7)
        v = rng.uniform(-5, 5, 2)
        d = _data(model, q, v)
        tau = A.inverse_dynamics(ARM, *q, *v, 0.0, 0.0, g)
        np.testing.assert_allclose(d.qfrc_bias, tau, rtol=0, atol=1e-9)


def test_bat_geometry_is_the_model_s_forward_kinematics():
    """MuJoCo's sites (J2, the bat's near end at a = l2 and its tip at l2 + lb) and ArmState's
    point at a random distance a from J2 lie where bat_opt.model.arm.bat_point puts them (1e-12 m)
    at 50 random poses. Bug caught: theta2 measured from the x axis instead of from link 1, the
    bat starting at J2 or ending at l2, an MJCF length off by the capsule radius."""
    sim = M.ArmSimulator(ARM, M.Settings.ideal())
    rng = np.random.default_rng(4)
    for q in _poses(50, 5):
        sim.reset(q)
        s = sim.state()
        for got, a in ((s.elbow, 0.0), (s.bat_near, ARM.l2), (s.bat_tip, ARM.l2 + ARM.lb)):
            np.testing.assert_allclose(got, A.bat_point(ARM, *q, a), rtol=0, atol=1e-12)
        a = rng.uniform(ARM.l2, ARM.l2 + ARM.lb)
        np.testing.assert_allclose(s.bat_point(a), A.bat_point(ARM, *q, a), rtol=0, atol=1e-12)


def test_link1_equivalent_body():
    """Table I's link 1 (sigma_1 = 0.2929 < m_1 d_1^2 = 0.666) cannot be a rigid body; the
    equivalent keeps sigma_1 about J1 and the first moment m_1 d_1, with a positive central
    inertia; a link 1 that is a rigid body is kept as given. Bug caught: a negative central
    inertia passed to MuJoCo (a compile error, or a silently clamped inertia that changes M11)."""
    m, d, c = M.link1_inertial(ARM)
    assert c > 0
    assert m * d == pytest.approx(ARM.m1 * ARM.d1, rel=1e-12)
    assert m * d * d + c == pytest.approx(ARM.sigma1, rel=1e-12)
    rigid = replace(ARM, sigma1=2 * ARM.m1 * ARM.d1**2)
    assert M.link1_inertial(rigid) == pytest.approx((rigid.m1, rigid.d1, ARM.m1 * ARM.d1**2), rel=1e-12)
    with pytest.raises(ValueError, match="sigmab"):
        M.mjcf(replace(ARM, sigmab=0.05))


def test_motors_saturate_at_the_torque_limits():
    """MuJoCo itself holds the applied joint torque to the arm's limits (60, 30 N m; the motors'
    ctrlrange), whatever the controller asks. Bug caught: an actuator without ctrlrange, or a
    limit on the wrong joint."""
    model = M.build_model(ARM, M.Settings())
    d = mujoco.MjData(model)
    d.ctrl[:] = (500.0, -500.0)
    mujoco.mj_forward(model, d)
    np.testing.assert_allclose(d.qfrc_actuator, (60.0, -30.0), rtol=0, atol=1e-12)


def test_settings_reject_bad_values():
    """Bad settings are a ValueError naming the field and the value. Bug caught: a negative
    damping or a physics rate that is not a multiple of the control rate silently simulated."""
    with pytest.raises(ValueError, match=r"Settings.damping = \(-1.0, 0.0\)"):
        M.Settings(damping=(-1.0, 0.0))
    with pytest.raises(ValueError, match="Settings.feedforward = 'exact'"):
        M.Settings(feedforward="exact")
    with pytest.raises(ValueError, match="latency_cycles"):
        M.Settings(latency_cycles=-1)
    P, _, C = _default()
    with pytest.raises(ValueError, match="not a whole multiple"):
        M.track(P.arm, C, M.Settings(physics_rate=1700.0))


# --- tracking the plan -----------------------------------------------------------------------

def _plan(P):
    planner = get_planner("discretised")
    plan = planner.solve(P, planner.Options())
    assert plan.ok, plan.reason
    # the stream as the planner samples it, sent on its own times: these tests are of the plant and
    # its controller, not of the robot's compensation of them (tests/sim/test_worlds.py has that)
    C = replace(build_commands(P, plan), lead_cycles=0)
    assert C.made, C.reason
    return plan, C


_CACHE = {}


def _default():
    if "default" not in _CACHE:
        P = default_problem()
        _CACHE["default"] = (P, *_plan(P))
    return _CACHE["default"]


def _hit(P, C, settings):
    return M.hit_state(P.arm, C, P.flight, P.object.shape, settings, theta2_range=P.theta2_limits,
                       gravity=P.model.gravity)


# --- an independent integration of the controller's law ------------------------------------------

def _reference(arm, C, until, settings, g=G, sub=8, start=None):
    """The arm under the controller's documented law, integrated without MuJoCo: bat_opt's rigid
    model (arm.mass_matrix plus the armature on the diagonal; arm.inverse_dynamics for Coriolis and
    gravity; viscous damping -D theta_dot) by classical RK4 at ``sub`` steps per control cycle
    (1/8 of MuJoCo's 0.5 ms at 500 Hz), with the torque held over each cycle: at tick k (time
    t0 + k T) the setpoint row j = k - latency (clipped to the stream), the feed-forward the
    inverse dynamics of row j with the acceleration (dq[j+1] - dq[j]) / T (ddq[j] at the hit row
    and the last), of the plant ("plant": damping and armature included), of the rigid Table I arm
    with its masses times feedforward_scale ("planner"), or none; PD on the error with the rate
    measured exactly or through the first-order filter of the encoder differences; the PD part
    clipped to pd_limit, the total to the arm's torque limits. The arm starts at rest in row 0's
    state at t0, or ``start`` = (k0, theta, theta_dot): at tick k0 in that state, the filter
    starting at its rates. Returns (tick times, theta and theta_dot at the ticks, theta and
    theta_dot at ``until``)."""
    S = settings
    T = 1.0 / C.rate
    q, v = np.array(C.q[0], float), np.array(C.dq[0], float)
    Arm_, Dmp = np.asarray(S.armature, float), np.asarray(S.damping, float)
    kp, kd = np.asarray(S.kp, float), np.asarray(S.kd, float)
    lim = np.asarray(S.torque_limit or arm.torque, float)
    scaled = replace(arm, m1=arm.m1 * S.feedforward_scale, m2=arm.m2 * S.feedforward_scale,
                     mb=arm.mb * S.feedforward_scale, sigma1=arm.sigma1 * S.feedforward_scale,
                     sigma2=arm.sigma2 * S.feedforward_scale, sigmab=arm.sigmab * S.feedforward_scale)

    def mass(a, q2, extra):
        m11, m12, m22 = A.mass_matrix(a, q2)
        return np.array([[m11 + extra[0], m12], [m12, m22 + extra[1]]])

    def acc(q, v, tau):
        h = np.array(A.inverse_dynamics(arm, q[0], q[1], v[0], v[1], 0.0, 0.0, g)) + Dmp * v
        return np.linalg.solve(mass(arm, q[1], Arm_), tau - h)

    k0 = 0
    if start is not None:
        k0, q, v = start[0], np.array(start[1], float), np.array(start[2], float)
    n, ticks, qs, vs = len(C.q), [], [], []
    v_filt, q_prev, k, t = v.copy(), q.copy(), k0, float(C.t0) + k0 * T
    while t < until - 1e-12:
        if S.velocity_filter is None:
            v_meas = v
        else:
            raw = (q - q_prev) / T if k > k0 else v_filt
            v_filt = v_filt + (1.0 - math.exp(-S.velocity_filter * T)) * (raw - v_filt)
            v_meas = v_filt
        q_prev = q.copy()
        j = min(max(k - S.latency_cycles, 0), n - 1)
        a = C.ddq[j] if j in (C.hit_index, n - 1) else (C.dq[j + 1] - C.dq[j]) * C.rate
        ff = np.zeros(2)
        if S.feedforward == "plant":
            ff = np.array(A.inverse_dynamics(arm, *C.q[j], *C.dq[j], *a, g)) + Arm_ * a + Dmp * C.dq[j]
        elif S.feedforward == "planner":
            ff = np.array(A.inverse_dynamics(scaled, *C.q[j], *C.dq[j], *a, g))
        pd = kp * (C.q[j] - q) + kd * (C.dq[j] - v_meas)
        if S.pd_limit is not None:
            pd = np.clip(pd, -np.asarray(S.pd_limit), S.pd_limit)
        tau = np.clip(ff + pd, -lim, lim)
        ticks.append(t), qs.append(q.copy()), vs.append(v.copy())
        step = min(T, until - t)
        h = step / sub
        for _ in range(sub):
            k1q, k1v = v, acc(q, v, tau)
            k2q, k2v = v + h / 2 * k1v, acc(q + h / 2 * k1q, v + h / 2 * k1v, tau)
            k3q, k3v = v + h / 2 * k2v, acc(q + h / 2 * k2q, v + h / 2 * k2v, tau)
            k4q, k4v = v + h * k3v, acc(q + h * k3q, v + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        k += 1
        t = float(C.t0) + k * T if step == T else until
    return np.array(ticks), np.array(qs), np.array(vs), q, v


def _zoh_bounds(arm, C, settings, g=G):
    """What the exact feed-forward held over a control cycle leaves, from the stream alone.

    Over cycle j the torque is the inverse dynamics at row j; by the cycle's end the pose and
    the rates have moved to row j + 1 at the same mean acceleration, so the torque the arm needs
    differs by dtau_j = ID(q[j+1], dq[j+1], a_j) - ID(q[j], dq[j], a_j), growing linearly over
    the cycle: a rate deficit (T / 2) M^-1 dtau_j per cycle and, held off by the PD, a position
    error dtau_j / (2 kp) (the ramp's mean against the stiffness). The PD loop of a joint
    (inertia M_ii, kp, kd) passes a disturbance with at most its resonance gain
    1 / (2 zeta sqrt(1 - zeta^2)), zeta = kd / (2 sqrt(kp M_ii)) (the WAM's gains: zeta 0.1-0.2,
    gain 3-5). Returns (rate bound [rad/s], angle bound [rad]) as norms over both joints."""
    S = settings
    kp, kd = np.asarray(S.kp, float), np.asarray(S.kd, float)
    dv = dq = 0.0
    gain = 1.0
    for j in range(C.hit_index):
        a = (C.dq[j + 1] - C.dq[j]) * C.rate
        m11, m12, m22 = A.mass_matrix(arm, C.q[j][1])
        Mm = np.array([[m11, m12], [m12, m22]]) + np.diag(S.armature)
        dtau = np.subtract(A.inverse_dynamics(arm, *C.q[j + 1], *C.dq[j + 1], *a, g),
                           A.inverse_dynamics(arm, *C.q[j], *C.dq[j], *a, g))
        dv = max(dv, float(np.linalg.norm(np.linalg.solve(Mm, dtau))) / (2.0 * C.rate))
        dq = max(dq, float(np.linalg.norm(dtau / (2.0 * kp))))
        zeta = kd / (2.0 * np.sqrt(kp * np.diag(Mm)))
        gain = max(gain, float(np.max(1.0 / (2.0 * zeta * np.sqrt(1.0 - zeta ** 2)))))
    return gain * dv, gain * dq


@pytest.mark.parametrize("name", ["default", "fig7_polygon", "capsule"])
@pytest.mark.parametrize("armature", [(0.0, 0.0), M.WAM_ARMATURE])
def test_exact_tracking_reaches_the_planned_hit(name, armature):
    """Issue 12: with zero damping, zero latency and exact feed-forward the arm tracked in MuJoCo
    first touches the object (its true outline on its flight) in the planned hit state, up to
    what the physics leaves, on the discretised planner's plans for the default problem, the
    Fig. 7 polygon and the capsule, with and without the WAM's armature.

    (1) MuJoCo is the controller's law integrated without MuJoCo (:func:`_reference`), at every
    tick and at the hit instant, to 1e-10 rad and 1e-8 rad/s: both integrate the same ODE with
    the same held torques, RK4 at 0.5 ms against 1/8 of it (MuJoCo at 2 against 4 kHz differs by
    2e-14 rad and 2e-12 rad/s: the agreement is round-off; measured 4e-14 rad, 4e-12 rad/s).
    (2) What is left against the plan is the held feed-forward's (:func:`_zoh_bounds`): the
    rates within the resonance gain times the per-cycle deficit (T / 2) |M^-1 dtau| (bounds
    5.3e-4 .. 1.1e-3 rad/s; measured <= 2.7e-4), plus the command's acceleration times the
    contact's time shift (0 here: the swing coasts at the hit); the angles, on the plan's coast to
    the actual contact time, within the gain times dtau / (2 kp) (bounds 6.5e-5 .. 9.4e-5 rad;
    measured <= 2.5e-5). (3) The contact comes early or late by the bat's displacement
    sqrt(|p|^2 + a^2) |dtheta| (and the planner's CONTACT_TOL) over the relative normal speed
    (bounds 1.0e-5 .. 1.8e-5 s; measured <= 3.4e-6 s), and the contact point moves with the
    object over that time and slides along the outline by its radius of curvature (at most 2
    bounding radii for these shapes: the ellipse's a^2 / b is 1.5) times the bat's turn (bounds
    5.3e-5 .. 9.0e-5 m; measured <= 1.5e-5 m); the bounds carry the written gains, not the module's.
    the bat's turn. Bug caught: the controller reading the row of the wrong tick, a feed-forward
    half a cycle late (9e-3 rad/s at the hit), torques held over the wrong interval, a gain or a
    torque limit other than the written ones, a contact test that fires on the bounding circle or
    misses a vertex contact, physics stepped at the control rate."""
    if name == "default":
        P, plan, C = _default()
    else:
        P = load_problem(EXAMPLES / f"{name}.toml")
        plan, C = _plan(P)
    S = M.Settings.ideal(armature=armature)
    hit = _hit(P, C, S)
    assert hit.touched
    g = P.model.gravity
    ticks, qs, vs, q_ref, v_ref = _reference(P.arm, C, hit.t_hit, replace(S, **WRITTEN), g)
    tr = hit.tracking
    np.testing.assert_allclose(tr.t, ticks, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.theta, qs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr.theta_dot, vs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(hit.theta, q_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(hit.theta_dot, v_ref, rtol=0, atol=1e-8)

    bound_v, bound_q = _zoh_bounds(P.arm, C, replace(S, **WRITTEN), g)
    p = np.asarray(plan.contact_point)
    a = math.hypot(*(p - P.arm.l1 * np.array([math.cos(plan.theta[0]), math.sin(plan.theta[0])])))
    n = np.asarray(plan.contact_normal)
    v_o = np.asarray(P.flight.at(plan.t_hit)[2:4], dtype=float)
    v_rel = abs(plan.v_bn - float(n @ v_o))
    bound_t = (math.hypot(np.linalg.norm(p), a) * bound_q + CONTACT_TOL) / v_rel
    dt = hit.t_hit - plan.t_hit
    assert abs(dt) <= bound_t, (dt, bound_t)
    coast = np.asarray(plan.theta) + np.asarray(plan.theta_dot) * dt
    assert np.linalg.norm(np.subtract(hit.theta, coast)) <= bound_q
    ddq = np.asarray(C.ddq[C.hit_index])
    assert np.linalg.norm(np.subtract(hit.theta_dot, plan.theta_dot)) <= bound_v + np.linalg.norm(ddq) * abs(dt)
    slide = 2.0 * P.object.shape.bounding_radius * math.sqrt(2.0) * bound_q
    assert np.linalg.norm(np.subtract(hit.contact.point, p)) <= np.linalg.norm(v_o) * bound_t + slide
    assert P.arm.l2 < hit.contact.a <= P.arm.l2 + P.arm.lb
    assert abs(hit.contact.distance) < 1e-9


def test_command_latency_delays_the_arm_by_one_cycle():
    """One control cycle of command latency (2 ms at 500 Hz) and otherwise the exact arm: at the
    planned hit time the arm is where the plan was one cycle earlier, theta - theta_plan =
    -theta_dot_plan * 2 ms (within 5 % of that shift, and the shift is 1.6 and 5.2 mrad here),
    and the contact comes later than planned. Bug caught: latency applied in the wrong direction
    (the arm ahead of its commands), counted in physics steps instead of control cycles, or not
    applied."""
    P, plan, C = _default()
    S = M.Settings.ideal(latency_cycles=1)
    tr = M.track(P.arm, C, S, until=plan.t_hit, theta2_range=P.theta2_limits, gravity=P.model.gravity)
    assert tr.final.t == pytest.approx(plan.t_hit, abs=1e-12)
    shift = -np.asarray(plan.theta_dot) / C.rate
    err = np.subtract(tr.final.theta, plan.theta)
    assert np.all(np.abs(shift) > 1e-3)
    np.testing.assert_allclose(err, shift, rtol=0.05)
    hit = _hit(P, C, S)
    assert hit.t_hit > plan.t_hit


def test_unmodelled_damping_lags_by_d_theta_dot_over_kp():
    """Viscous joint damping D the feed-forward does not know (the planner's model) is a torque
    -D theta_dot the PD must supply: quasi-statically from its error, kp e = D theta_dot, so the
    arm lags by e = -D theta_dot / kp (kd's share vanishes as the rate settles). The reference is
    the datasheet's damping (1.15 and 0.234 N m s/rad) and libbarrett's written gains, not the
    module's constants: MuJoCo's lag equals the independent integration of the controller's law
    (:func:`_reference`, 1e-10 rad as in the exact test), and that lag is the quasi-static one
    within 10 % (0.37 and 1.2 mrad at the planned hit; the rate is still changing there). With
    the damping known to the feed-forward ("plant") it is gone (below 5 % of it). Bug caught:
    damping with the wrong sign (the arm ahead), not applied, or applied twice; a module gain or
    damping other than the written one (the module's lag predicted from its own gains would
    follow the typo)."""
    P, plan, C = _default()
    kw = dict(until=plan.t_hit, theta2_range=P.theta2_limits, gravity=P.model.gravity)
    S = M.Settings.ideal(damping=M.WAM_DAMPING, feedforward="planner")
    tr = M.track(P.arm, C, S, **kw)
    _, _, _, q_ref, _ = _reference(P.arm, C, plan.t_hit, replace(S, damping=DATASHEET_DAMPING, **WRITTEN), P.model.gravity)
    np.testing.assert_allclose(tr.final.theta, q_ref, rtol=0, atol=1e-10)
    predicted = -np.asarray(DATASHEET_DAMPING) * np.asarray(plan.theta_dot) / np.asarray(WRITTEN["kp"])
    np.testing.assert_allclose(np.subtract(q_ref, plan.theta), predicted, rtol=0.10)
    tr = M.track(P.arm, C, M.Settings.ideal(damping=M.WAM_DAMPING, feedforward="plant"), **kw)
    assert np.all(np.abs(np.subtract(tr.final.theta, plan.theta)) < 0.05 * np.abs(predicted))


def test_torque_saturation_clips_and_the_arm_falls_behind():
    """With torque limits far below what the swing needs (5 and 2 N m), every applied torque
    stays inside them, the controller's demand exceeds them (the clip acts), and the arm falls
    measurably behind the plan (more than 0.1 rad on some joint at the planned hit). Bug caught:
    a limit that is reported but not applied, or applied to the PD part only."""
    P, plan, C = _default()
    S = M.Settings.ideal(torque_limit=(5.0, 2.0))
    tr = M.track(P.arm, C, S, until=plan.t_hit, theta2_range=P.theta2_limits, gravity=P.model.gravity)
    assert np.all(np.abs(tr.torque) <= np.array([5.0, 2.0]) + 1e-12)
    assert tr.saturated[:, 0].any() and tr.saturated[:, 1].any()
    assert np.max(np.abs(np.subtract(tr.final.theta, plan.theta))) > 0.1


def test_same_input_same_output():
    """Two runs of the realistic truth on the same plan give the same hit and the same time
    series, bit for bit. Bug caught: state leaking between simulators (a shared MjData or a
    model whose timestep the bisection left changed), or randomness without a seed."""
    P, plan, C = _default()
    a, b = _hit(P, C, M.Settings.realistic()), _hit(P, C, M.Settings.realistic())
    assert a.touched and (a.t_hit, a.theta, a.theta_dot) == (b.t_hit, b.theta, b.theta_dot)
    for key in ("t", "theta", "theta_dot", "torque_demand", "torque"):
        np.testing.assert_array_equal(getattr(a.tracking, key), getattr(b.tracking, key))


def test_realistic_truth_misses_the_plan_measurably_but_hits():
    """The realistic truth (damping, armature, latency, the planner's feed-forward, filtered
    rates) still hits the default problem's ellipse on the bat, but not in the planned state:
    more than 1e-3 rad off on some joint, yet within 0.05 rad and 0.1 rad/s (a WAM tracks
    this swing). Bug caught: a realistic setting that silently is the ideal one, or one that
    wrecks the tracking."""
    P, plan, C = _default()
    hit = _hit(P, C, M.Settings.realistic())
    assert hit.touched and P.arm.l2 < hit.contact.a <= P.arm.l2 + P.arm.lb
    # the realistic arm is the controller's law with every realistic setting, integrated without
    # MuJoCo from the written values (latency 1 cycle, the encoders' 180 rad/s filter, the
    # datasheet's damping, the armature, the planner's feed-forward): the same to round-off
    ref = replace(M.Settings(), damping=DATASHEET_DAMPING, velocity_filter=180.0, latency_cycles=1,
                  feedforward="planner", **WRITTEN)
    _, qs, vs, q_ref, v_ref = _reference(P.arm, C, hit.t_hit, ref, P.model.gravity)
    np.testing.assert_allclose(hit.tracking.theta, qs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(hit.theta, q_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(hit.theta_dot, v_ref, rtol=0, atol=1e-8)
    err = np.abs(np.subtract(hit.theta, plan.theta))
    assert err.max() > 1e-3
    assert err.max() < 0.05 and np.max(np.abs(np.subtract(hit.theta_dot, plan.theta_dot))) < 0.1


def test_an_arm_started_off_its_stream_mid_swing_is_the_independent_integration():
    """The realistic arm reset mid-swing (row 100, 0.2 s) at the stream's rates but 20 and -40 mrad
    off its pose: the PD asks for kp e = 50 and -20 N m, beyond libbarrett's 20 and 15 N m limit,
    so the clip binds, and the rate filter starts from rates that are not 0. 60 ms of it equal
    the controller's law integrated without MuJoCo (:func:`_reference` from the same state), to
    1e-10 rad and 1e-8 rad/s as in the exact test. Bug caught: the PD limit not applied (an arm
    started from rest on its stream never reaches it), the filter's first tick fed a zero
    encoder difference instead of its initial rates (invisible from rest), the setpoint row
    taken by truncating the clock instead of rounding it (a cycle late on a clock 1 ps early)."""
    P, plan, C = _default()
    k0, off = 100, np.array([0.02, -0.04])
    assert np.all(np.abs(np.asarray(WRITTEN["kp"]) * off) > np.asarray(WRITTEN["pd_limit"]))
    assert np.all(np.abs(C.dq[k0]) > 0.1)
    S = M.Settings.realistic()
    sim = M.ArmSimulator(P.arm, S, P.theta2_limits, P.model.gravity)
    # the clock a picosecond before row k0's time, as a time computed in floating point may be:
    # the controller reads the nearest row, k0 (moving the arm by 1e-12 s changes it by ~3e-12 rad)
    sim.reset(C.q[k0] + off, C.dq[k0], C.t0 + k0 / C.rate - 1e-12)
    sim.follow(C)
    end = C.t0 + k0 / C.rate + 0.06
    tr = sim.run(end - 1e-12)
    ref = replace(S, damping=DATASHEET_DAMPING, velocity_filter=180.0, latency_cycles=1, feedforward="planner", **WRITTEN)
    _, qs, vs, q_ref, v_ref = _reference(P.arm, C, end, ref, P.model.gravity, start=(k0, C.q[k0] + off, C.dq[k0]))
    np.testing.assert_allclose(tr.theta, qs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(tr.theta_dot, vs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(tr.final.theta, q_ref, rtol=0, atol=1e-10)


def test_a_bat_of_some_radius_touches_an_object_within_that_radius_of_its_line():
    """A bat of radius 2 cm and the default ellipse beside the bat's middle, its major axis (7.5
    cm, the bounding radius) along the bat's normal and its centre 8.5 cm from the line: the
    outline is 1 cm from the line, so inside the bat's radius (separation -1 cm, a touch), and
    1 cm clear of a bat of radius 0. Bug caught: the quick far-away test measuring the bounding
    circle against the bat's line and not its surface (a fat bat's touches missed)."""
    P = default_problem()
    sim = M.ArmSimulator(ARM, M.Settings.ideal())
    sim.reset((0.3, 1.5))
    s = sim.state()
    (ax, ay), (bx, by) = s.bat_near, s.bat_tip
    n = np.array([-(by - ay), bx - ax]) / ARM.lb
    R = P.object.shape.bounding_radius
    centre = np.asarray(s.bat_point(ARM.l2 + ARM.lb / 2)) + (R + 0.01) * n
    angle = math.atan2(n[1], n[0])      # the ellipse's major (body x) axis along n
    assert M.separation(s, centre, angle, P.object.shape).distance == pytest.approx(0.01, abs=1e-9)
    assert M.separation(s, centre, angle, P.object.shape, radius=0.02).distance == pytest.approx(-0.01, abs=1e-9)
    pose = lambda t: (*centre, angle)
    assert M.BatContact(pose, P.object.shape, radius=0.02)(s)
    assert not M.BatContact(pose, P.object.shape, radius=0.0)(s)


def test_switching_the_command_stream_retargets_the_arm():
    """A second stream given mid-run (a replan) is tracked from the next tick: the setpoints
    recorded after the switch are the new stream's rows. Bug caught: the first stream kept after
    follow(), or the switch applied one cycle late on top of the latency."""
    P, plan, C = _default()
    sim = M.ArmSimulator(P.arm, M.Settings.ideal(), P.theta2_limits, P.model.gravity)
    sim.reset(C.q[0], C.dq[0], C.t0)
    sim.follow(C)
    sim.run(0.1)
    held = replace(C, q=np.tile(C.q[50], (len(C.q), 1)), dq=np.zeros_like(C.dq), ddq=np.zeros_like(C.ddq))
    sim.follow(held)
    tr = sim.run(0.2)
    np.testing.assert_array_equal(tr.q_cmd, np.tile(C.q[50], (len(tr.t), 1)))


# --- the contact geometry --------------------------------------------------------------------

def _brute_distance(state, centre, angle, shape):
    """Distance between the bat segment and the outline by brute force: the closed outline
    (shape.outline, 2000 points; a polygon's vertices) with every edge between consecutive
    points sampled every 20 um or finer, and the nearest of those to the segment (an upper bound
    on the distance, above it by at most the chords' sag and (20 um)^2 / (2 distance))."""
    v = shape.outline(2000)
    v = np.vstack([v, v[:1]])
    out = np.concatenate([v[i] + np.linspace(0, 1, max(2, math.ceil(np.hypot(*(v[i + 1] - v[i])) / 2e-5)),
                                             endpoint=False)[:, None] * (v[i + 1] - v[i])
                          for i in range(len(v) - 1)])
    c, s_ = math.cos(angle), math.sin(angle)
    pts = np.column_stack([centre[0] + c * out[:, 0] - s_ * out[:, 1], centre[1] + s_ * out[:, 0] + c * out[:, 1]])
    a, b = np.array(state.bat_near), np.array(state.bat_tip)
    ab = b - a
    u = np.clip((pts - a) @ ab / (ab @ ab), 0, 1)
    return np.hypot(*(pts - a - u[:, None] * ab).T).min()


@pytest.mark.parametrize("kind", ["ellipse", "polygon", "capsule"])
def test_separation_is_the_distance_between_bat_and_outline(kind):
    """For objects placed at random near the bat (facing its side or beyond its ends) and clear
    of it, separation() equals the brute-force distance between the bat segment and the densely
    sampled outline (to 1e-6 m, the sampling's resolution), and its normal and point are
    consistent (the point on the outline, the distance measured along the normal). Bug caught:
    a gap measured to the bat's infinite line (an object beyond the tip counted as touching),
    a support point taken along +n instead of -n, a refinement stuck on a sampled direction."""
    P = {"ellipse": default_problem(), "polygon": load_problem(EXAMPLES / "fig8b_hexagon.toml"),
         "capsule": load_problem(EXAMPLES / "capsule.toml")}[kind]
    shape = P.object.shape
    assert shape.kind == kind
    sim = M.ArmSimulator(ARM, M.Settings.ideal())
    rng = np.random.default_rng(7)
    checked = 0
    for q in _poses(40, 8):
        sim.reset(q)
        s = sim.state()
        a = rng.uniform(ARM.l2 - 0.1, ARM.l2 + ARM.lb + 0.1)
        off = rng.uniform(-0.15, 0.15)
        bx, by = s.bat_point(a)
        ux, uy = -(s.bat_tip[1] - s.bat_near[1]) / ARM.lb, (s.bat_tip[0] - s.bat_near[0]) / ARM.lb
        centre = (bx + off * ux, by + off * uy)
        angle = rng.uniform(-math.pi, math.pi)
        ref = _brute_distance(s, centre, angle, shape)
        if ref < 1e-3:
            continue
        sep = M.separation(s, centre, angle, shape)
        assert sep.distance == pytest.approx(ref, abs=1e-6)
        # the contact point lies on the outline: it is the support point along -normal
        r = shape.support(angle, *sep.normal)
        np.testing.assert_allclose(sep.point, (centre[0] + float(r[0]), centre[1] + float(r[1])), atol=1e-12)
        checked += 1
    assert checked >= 20


def test_separation_is_negative_when_the_bat_cuts_the_object():
    """An ellipse whose centre lies on the bat overlaps it: the separation is negative (minus
    the depth along the normal, here between the semi-minor and semi-major axis), and the
    contact test fires. Bug caught: an absolute distance (never negative), so a bat that has
    passed into the object between two steps is never seen to touch."""
    P = default_problem()
    sim = M.ArmSimulator(ARM, M.Settings.ideal())
    sim.reset((0.3, 1.5))
    s = sim.state()
    centre = s.bat_point(ARM.l2 + ARM.lb / 2)
    sep = M.separation(s, centre, 0.4, P.object.shape)
    a_, b_ = sorted(P.object.shape.parameters()["semi_axes"])
    assert -b_ - 1e-9 <= sep.distance <= -a_ + 1e-9
    contact = M.BatContact(lambda t: (*centre, 0.4), P.object.shape)
    assert contact(s)


def test_benchmark_runs_in_quick_mode():
    """benchmarks/mujoco_tracking.py runs in its quick mode and prints its table. Bug caught: the
    benchmark broken by an API change of this module, which nothing else runs."""
    env = dict(os.environ, BAT_OPT_QUICK="1", MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "mujoco_tracking.py")], capture_output=True,
                       text=True, env=env, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "| problem | truth | touched |" in r.stdout
    assert "CPU per simulated second" in r.stdout


def test_an_impulse_on_the_arm_adds_its_rate_change():
    """change_velocity(delta) (the impact's qdot+ - qdot-) adds delta to MuJoCo's joint rates and
    leaves the pose: read back through state(). Bug caught: the change subtracted (the arm sped
    up by an impact that should slow it), or applied to the pose."""
    sim = M.ArmSimulator(ARM, M.Settings.ideal())
    sim.reset((0.3, 1.5), (1.0, -2.0))
    before = sim.state()
    sim.change_velocity((0.25, -0.5))
    after = sim.state()
    assert after.theta == before.theta
    np.testing.assert_allclose(after.theta_dot, (1.25, -2.5), rtol=0, atol=1e-15)
