"""The TOPP-RA swing generator (bat_opt.trajectory.toppra_swing): the hit state at the end, the velocity,
acceleration and torque limits at 500 Hz and between the grid points, clean failures, and the
generator end to end through bat_opt.trajectory.commands.build_commands.

Tolerances. TOPP-RA enforces its constraints at the grid points only; between them the sampled
velocity overshoots by up to about 1e-4 of the limit with 100 grid intervals (measured on the
default problem and the examples, largest at the end of the swing where the path bends most).
The generator tightens the limits by MARGIN = 1e-3 (the velocity limit not below the hit speed),
so the sampled values are held to the true limits with only LIMIT_RTOL = 1e-6 (float round-off),
the tolerance build_commands uses. The one exception is a hit speed within ~1e-4 of the velocity
limit, where the margin cannot be applied at the end: test_hit_speed_at_the_limit states it.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from bat_opt import default_problem, load_problem
from bat_opt.model.arm import inverse_dynamics
from bat_opt.trajectory.base import LIMIT_RTOL, Limits, SwingResult
from bat_opt.trajectory.commands import HIT_POSITION_TOL, HIT_VELOCITY_TOL, build_commands
from bat_opt.trajectory.ruckig_swing import ruckig_swing
from bat_opt.planners.discretised import plan as discretised_plan
from bat_opt.trajectory.toppra_swing import (END_TOL, MARGIN, ToppraSegment, hit_path, joint_time_bound, parametrize,
                                  swing_constraints, toppra_swing)

from conftest import EXAMPLES

pytest.importorskip("toppra")

RATE = 500.0


def _problem(name):
    if name == "default":
        return default_problem()
    return load_problem(EXAMPLES / f"{name}.toml")


CASES = [("default", 0.38), ("default", 0.42), ("default", 0.45), ("default", 0.5),
         ("fig8a_pingpong", None), ("fig8b_hexagon", None)]


@pytest.fixture(scope="module")
def swings():
    """(name, problem, plan, limits, SwingResult) for every case whose plan has a hit."""
    out = []
    for name, t in CASES:
        P = _problem(name)
        plan = discretised_plan(P, hit_time=t)
        if plan.ok:
            limits = Limits.of(P.arm)
            out.append((name, t, P, plan, limits, toppra_swing(P, plan, limits)))
    return out


def _sampled(P, seg, rate=RATE):
    t = np.append(np.arange(seg.start, seg.end, 1.0 / rate), seg.end)
    q, dq, ddq = seg.sample(t)
    tau = np.stack(inverse_dynamics(P.arm, q[:, 0], q[:, 1], dq[:, 0], dq[:, 1], ddq[:, 0], ddq[:, 1],
                                    P.model.gravity), axis=-1)
    return t, q, dq, ddq, tau


def _assert_within(values, limit, what, rtol=LIMIT_RTOL):
    peak = np.max(np.abs(values), axis=0)
    assert np.all(peak <= np.asarray(limit) * (1.0 + rtol)), f"{what}: peak {peak} beyond {limit}"


def test_joint_time_bound():
    # accelerate, decelerate: rest to rest over 1 rad at 8 rad/s^2 takes 2 sqrt(1/8)
    assert joint_time_bound(1.0, 0.0, 10.0, 8.0) == pytest.approx(2.0 * math.sqrt(1.0 / 8.0))
    # straight acceleration to the hit rate: d = v^2 / 2a
    assert joint_time_bound(0.25, 2.0, 10.0, 8.0) == pytest.approx(0.25)
    # cruise: 0.85 rad/s reached after 0.10625 s and 0.0452 rad, the rest at 0.85
    assert joint_time_bound(-0.3, -0.85, 0.85, 8.0) == pytest.approx(0.10625 + (0.3 - 0.85**2 / 16) / 0.85)
    # wind back first: d = 0 with v > 0 needs a back swing of v^2 / 2a, there and back, then v / a
    assert joint_time_bound(0.0, 2.0, 10.0, 8.0) == pytest.approx(2.0 * math.sqrt(0.25 / 8.0) + 0.25)
    assert joint_time_bound(0.1, 11.0, 10.0, 8.0) == math.inf
    # symmetric in the sign
    assert joint_time_bound(-0.4, -1.5, 2.0, 8.0) == pytest.approx(joint_time_bound(0.4, 1.5, 2.0, 8.0))


def test_default_and_example_swings_reach_the_hit_state_within_the_limits(swings):
    assert len(swings) >= 5          # 0.5 has no feasible hit on the default problem
    ok = [s for s in swings if s[-1].ok]
    assert {(n, t) for n, t, *_ in ok} >= {("default", 0.45), ("fig8a_pingpong", None), ("fig8b_hexagon", None)}
    for name, t, P, plan, limits, res in ok:
        seg = res.segment
        assert isinstance(seg, ToppraSegment) and seg.name == "toppra" and seg.jerk_limited is False
        assert res.generator == "toppra" and res.message
        budget = plan.t_hit - P.task.planning_latency
        assert res.budget == pytest.approx(budget)
        assert res.time_optimal == pytest.approx(seg.duration) and 0.0 < seg.duration <= budget + 1e-12
        assert seg.start == pytest.approx(plan.t_hit - seg.duration, abs=1e-12)
        assert seg.end == pytest.approx(plan.t_hit, abs=1e-12) and seg.start >= P.task.planning_latency - 1e-12
        # no swing under the velocity and acceleration limits can be shorter than the 1-D bound,
        # and the cubic path comes close to it (measured: 0.05-1.3 % above)
        assert seg.lower_bound * (1 - 1e-9) <= seg.duration <= 1.02 * seg.lower_bound
        t_s, q, dq, ddq, tau = _sampled(P, seg)
        # the hit state at the end (issue tolerances; by construction within END_TOL = 1e-6)
        assert np.max(np.abs(q[-1] - plan.theta)) <= min(HIT_POSITION_TOL, END_TOL)
        assert np.max(np.abs(dq[-1] - plan.theta_dot)) <= min(HIT_VELOCITY_TOL, END_TOL)
        # from rest at the initial pose
        assert np.max(np.abs(q[0] - P.task.initial_pose)) <= 1e-12 and np.max(np.abs(dq[0])) <= 1e-12
        _assert_within(dq, limits.velocity, f"{name} {t} velocity")
        _assert_within(ddq, limits.acceleration, f"{name} {t} acceleration")
        _assert_within(tau, limits.torque, f"{name} {t} torque")
        # the planar joint ranges along the path
        (a1, b1), (a2, b2) = P.arm.theta1_range, P.theta2_limits
        assert a1 <= q[:, 0].min() and q[:, 0].max() <= b1 and a2 <= q[:, 1].min() and q[:, 1].max() <= b2


def test_limits_hold_between_the_grid_points(swings):
    """Sampled at 20 kHz (about 40 samples per grid interval) the true limits still hold: the
    between-grid overshoot (~1e-4) stays inside MARGIN."""
    for name, t, P, plan, limits, res in swings:
        if res.ok:
            _, q, dq, ddq, tau = _sampled(P, res.segment, rate=20000.0)
            _assert_within(dq, limits.velocity, f"{name} {t} velocity")
            _assert_within(ddq, limits.acceleration, f"{name} {t} acceleration")
            _assert_within(tau, limits.torque, f"{name} {t} torque")
            # the acceleration limit is used: TOPP-RA is time-optimal
            assert np.max(np.abs(ddq) / np.asarray(limits.acceleration)) >= 1.0 - 2 * MARGIN


def test_binding_torque_limits_are_respected():
    """With torque limits low enough to bind (40 and 8 N m; the defaults 60 and 30 never do on
    these problems) the swing is slower (Fig. 8b: 0.209 -> 0.221 s) and its torques stay within
    the limits."""
    P = _problem("fig8b_hexagon")
    plan = discretised_plan(P)
    free = toppra_swing(P, plan, Limits.of(P.arm))
    limits = replace(Limits.of(P.arm), torque=(40.0, 8.0))
    res = toppra_swing(P, plan, limits)
    assert free.ok and res.ok, res.message
    assert res.time_optimal > free.time_optimal * 1.02
    for rate in (RATE, 20000.0):
        _, _, _, _, tau = _sampled(P, res.segment, rate)
        _assert_within(tau, limits.torque, "torque")
    assert np.max(np.abs(tau) / np.asarray(limits.torque)) >= 1.0 - 2 * MARGIN     # it binds
    _, _, _, _, tau_free = _sampled(P, free.segment)
    assert np.max(np.abs(tau_free[:, 1])) > 8.0


def test_segment_matches_toppras_own_trajectory(swings):
    """ToppraSegment evaluates ParametrizeConstAccel's formulas for all times at once: the same
    numbers as toppra's trajectory object; outside the segment it clips (rest before, hit after)."""
    name, t, P, plan, limits, res = next(s for s in swings if s[-1].ok)
    seg = res.segment
    assert seg.duration == pytest.approx(seg.trajectory.duration, rel=1e-12)
    tau = np.linspace(0.0, seg.duration, 301)
    q, dq, ddq = seg.sample(seg.start + tau)
    for order, mine in enumerate((q, dq, ddq)):
        np.testing.assert_allclose(mine, seg.trajectory(tau, order), rtol=1e-9, atol=1e-9)
    q, dq, ddq = seg.sample(np.array([seg.start - 1.0, seg.end + 1.0]))
    np.testing.assert_allclose(q[0], P.task.initial_pose, atol=1e-12)
    np.testing.assert_allclose(dq[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[1], plan.theta, atol=END_TOL)
    np.testing.assert_allclose(dq[1], plan.theta_dot, atol=END_TOL)
    assert seg.sample(np.array([]))[0].shape == (0, 2)


def test_torque_constraint_matches_toppras_joint_torque_constraint():
    """The batched coefficients equal toppra's own JointTorqueConstraint loop over inv_dyn; and
    inv_dyn follows toppra's convention (q, qd, qdd) -> tau of shape (dof,)."""
    import toppra.constraint as tc

    P = default_problem()
    plan = discretised_plan(P, hit_time=0.45)
    limits = Limits.of(P.arm)
    mine = swing_constraints(P, limits, plan.theta_dot)[2]
    assert isinstance(mine, tc.JointTorqueConstraint)
    np.testing.assert_allclose(mine.tau_lim, [[-60.0 * (1 - MARGIN), 60.0 * (1 - MARGIN)],
                                              [-30.0 * (1 - MARGIN), 30.0 * (1 - MARGIN)]])
    q, qd, qdd = np.array([0.3, 2.0]), np.array([0.5, -2.0]), np.array([4.0, -30.0])
    tau = mine.inv_dyn(q, qd, qdd)
    assert tau.shape == (2,)
    np.testing.assert_allclose(tau, inverse_dynamics(P.arm, *q, *qd, *qdd, P.model.gravity))
    base = tc.JointTorqueConstraint(mine.inv_dyn, mine.tau_lim, np.zeros(2),
                                    discretization_scheme=tc.DiscretizationType.Interpolation)
    path = hit_path(P.task.initial_pose, plan.theta, plan.theta_dot, 0.25)
    grid = np.linspace(0.0, 0.25, 41)
    for x, y in zip(mine.compute_constraint_params(path, grid), base.compute_constraint_params(path, grid)):
        if x is None:
            assert y is None
        else:
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-9)


def test_the_path_ends_with_the_hit_velocity():
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.42)
    for T in (0.1, 0.3, 0.6):
        path = hit_path(P.task.initial_pose, plan.theta, plan.theta_dot, T)
        np.testing.assert_allclose(path(0.0), P.task.initial_pose, atol=1e-14)
        np.testing.assert_allclose(path(T), plan.theta, atol=1e-12)
        np.testing.assert_allclose(path(T, 1), plan.theta_dot, atol=1e-12)
        np.testing.assert_allclose(path(0.0, 2), 0.0, atol=1e-9)


def test_hit_speed_beyond_the_limit_fails_cleanly():
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.45)
    bad = replace(plan, theta_dot=(-0.9, plan.theta_dot[1]))          # Omega_1 = 0.85
    res = toppra_swing(P, bad, Limits.of(P.arm))
    assert isinstance(res, SwingResult) and not res.ok and res.segment is None
    assert "joint 1" in res.message and "velocity limit" in res.message
    assert res.budget == pytest.approx(plan.t_hit - P.task.planning_latency)


def test_too_short_a_budget_fails_cleanly():
    """The same hit state 0.2 s after planning starts: the swing takes about 0.3 s."""
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.45)
    res = toppra_swing(P, replace(plan, t_hit=0.2), Limits.of(P.arm))
    assert not res.ok and res.segment is None
    assert res.budget == pytest.approx(0.2 - P.task.planning_latency)
    assert res.time_optimal > res.budget and math.isfinite(res.time_optimal)
    assert "longer than" in res.message
    # and so does a planning latency that leaves no time at all
    late = replace(P, task=replace(P.task, planning_latency=0.5))
    res = toppra_swing(late, plan, Limits.of(P.arm))
    assert not res.ok and "no time to swing" in res.message


def test_uncontrollable_paths_fail_cleanly_with_the_return_code():
    """A path time scale far too small bends the path so hard before the hit that s_dot = 1 is
    infeasible there: TOPP-RA's FailUncontrollable is reported, nothing raised."""
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.45)
    limits = Limits.of(P.arm)
    path = hit_path(P.task.initial_pose, plan.theta, plan.theta_dot, 0.02)
    traj, data = parametrize(path, swing_constraints(P, limits, plan.theta_dot))
    assert traj is None and data.return_code.name == "FailUncontrollable"
    res = toppra_swing(P, plan, limits, time_scales=[0.02, 0.03])
    assert not res.ok and "FailUncontrollable" in res.message and "T = 0.020 s" in res.message
    # a plan without a hit
    none = discretised_plan(P, hit_time=0.5)
    assert not none.ok
    res = toppra_swing(P, none, limits)
    assert not res.ok and "no hit" in res.message


def test_hit_speed_at_the_limit():
    """theta1_dot exactly at Omega_1: the margin cannot be applied at the end of the swing, where
    the between-grid overshoot is then measured at about 3e-5 of the limit (100 grid
    intervals): held to 1e-4 here, beyond build_commands' 1e-6."""
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.42)
    limits = Limits.of(P.arm)
    at = replace(plan, theta_dot=(-limits.velocity[0], plan.theta_dot[1]))
    res = toppra_swing(P, at, limits)
    assert res.ok, res.message
    _, _, dq, _, _ = _sampled(P, res.segment, rate=20000.0)
    _assert_within(dq, limits.velocity, "velocity", rtol=1e-4)
    assert np.max(np.abs(dq[-1] - at.theta_dot)) <= END_TOL


def test_toppra_fits_every_budget_ruckig_fits(swings):
    """No jerk limit and a path close to the 1-D bound: TOPP-RA's swing is shorter than Ruckig's
    jerk-limited one on every plan here (measured: 2-5 ms shorter)."""
    for name, t, P, plan, limits, res in swings:
        r = ruckig_swing(P, plan, limits)
        assert res.time_optimal < r.time_optimal
        assert res.ok or not r.ok


def test_build_commands_end_to_end():
    P = _problem("fig8a_pingpong")
    plan = discretised_plan(P)
    cmd = build_commands(P, plan, "toppra")
    assert cmd.made, cmd.reason
    assert cmd.generator == "toppra" and cmd.swing.ok and cmd.swing.segment.name == "toppra"
    assert cmd.swing_start == pytest.approx(plan.t_hit - cmd.swing.time_optimal)
    h = cmd.hit_index
    assert cmd.t_hit == pytest.approx(plan.t_hit)
    assert cmd.checks["hit position"][2] and cmd.checks["hit velocity"][2]
    # every check but the jerk rows (TOPP-RA's acceleration steps: reported, not held to a limit)
    bad = {k: v for k, v in cmd.checks.items() if v[2] is False and not k.startswith("jerk")}
    assert not bad, bad
    # the rows before the swing are at rest at the initial pose, the row before the hit on the swing
    before = cmd.t + cmd.t0 < cmd.swing_start - 1e-12
    assert before.any()
    np.testing.assert_allclose(cmd.q[before], np.tile(P.task.initial_pose, (before.sum(), 1)))
    assert np.max(np.abs(cmd.dq[before])) == 0.0
    q, dq, _ = cmd.swing.segment.sample(np.array([cmd.t[h - 1] + cmd.t0]))
    np.testing.assert_allclose(cmd.q[h - 1], q[0])
    np.testing.assert_allclose(cmd.dq[h - 1], dq[0])
