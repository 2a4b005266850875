"""WAM joint commands: the swing generators, the follow-through, the exported files.

The dynamics they rely on (inverse dynamics, braking distance) are tested in
tests/model/test_dynamics.py, the `bat-opt export` command in tests/cli/test_export_cli.py."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from bat_opt import default_problem
from bat_opt.trajectory.base import LIMIT_RTOL, Limits
from bat_opt.trajectory.commands import HIT_POSITION_TOL, HIT_VELOCITY_TOL, build_commands
from bat_opt.planners.discretised import plan as discretised_plan
from bat_opt.trajectory.export import read, render
from bat_opt.analysis.random_problems import random_problems
from bat_opt import solve


def jerk_limited(P):
    return replace(P, model=replace(P.model, swing="jerk-limited"))


@pytest.fixture(scope="module")
def default_commands():
    P = default_problem()
    plan = discretised_plan(P)
    return P, plan, build_commands(P, plan, "ruckig")


def test_ruckig_swing_passes_through_the_hit_state(default_commands):
    P, plan, cmd = default_commands
    assert cmd.ok, cmd.failed()
    h = cmd.hit_index
    assert np.max(np.abs(cmd.q[h] - plan.theta)) <= HIT_POSITION_TOL
    assert np.max(np.abs(cmd.dq[h] - plan.theta_dot)) <= HIT_VELOCITY_TOL
    assert cmd.t[h] + cmd.t0 == pytest.approx(plan.t_hit, abs=1e-12)
    assert np.allclose(np.diff(cmd.t), 1.0 / cmd.rate)
    # rest before the swing, and at rest at the end
    before = cmd.t + cmd.t0 < cmd.swing_start
    assert np.all(cmd.q[before] == P.task.initial_pose) and np.all(cmd.dq[before] == 0)
    assert np.allclose(cmd.dq[-5:], 0.0) and np.allclose(cmd.ddq[-5:], 0.0)


def test_the_sampled_swing_reaches_the_hit_state_between_ticks():
    """The swing itself (not the hit row the sampler writes) ends in the hit state: sample the
    segment just before the hit and extrapolate (Taylor, with the sampled acceleration)."""
    P = default_problem()
    plan = discretised_plan(P)
    cmd = build_commands(P, plan, "ruckig")
    seg = cmd.swing.segment
    t = plan.t_hit - 1e-4
    q, dq, ddq = seg.sample(np.array([t]))
    assert np.max(np.abs(q[0] + dq[0] * 1e-4 - plan.theta)) < HIT_POSITION_TOL
    assert np.max(np.abs(dq[0] + ddq[0] * 1e-4 - plan.theta_dot)) < HIT_VELOCITY_TOL


def _within_limits(P, cmd, jerk=True):
    lim = Limits.of(P.arm)
    h = cmd.hit_index
    for k in range(2):
        assert np.max(np.abs(cmd.dq[:h + 1, k])) <= lim.velocity[k] * (1 + LIMIT_RTOL)
        assert np.max(np.abs(cmd.ddq[:, k])) <= lim.acceleration[k] * (1 + LIMIT_RTOL) + 1e-9
        if jerk:
            assert np.max(np.abs(np.diff(cmd.ddq[:, k]))) * cmd.rate <= lim.jerk[k] * (1 + LIMIT_RTOL) + 1e-6
    assert cmd.q[:, 0].min() >= P.arm.theta1_range[0] - 1e-9 and cmd.q[:, 0].max() <= P.arm.theta1_range[1] + 1e-9


def test_limits_honoured_on_random_plans():
    """Every Ruckig export of a jerk-limited plan of 30 random problems keeps every sample inside
    the velocity, acceleration and jerk limits and the joint ranges, and fits its budget."""
    n = 0
    for P in random_problems(30, seed=11):
        P = jerk_limited(P)
        for plan in (discretised_plan(P), solve(P, "nlp")):
            if not plan.ok:
                continue
            cmd = build_commands(P, plan, "ruckig")
            assert cmd.made, cmd.reason   # the swing fits: (29) has the jerk ramps
            _within_limits(P, cmd)
            assert cmd.checks["hit position"][2] and cmd.checks["hit velocity"][2]
            n += 1
    assert n >= 8


def test_paper_generator_reports_unbounded_jerk(default_commands):
    P, plan, _ = default_commands
    cmd = build_commands(P, plan, "paper")
    assert cmd.swing_start == pytest.approx(plan.t_hit - plan.tau)
    assert cmd.checks["jerk 1 (finite differences)"][2] is None
    assert any("jerk unbounded" in n for n in cmd.notes)
    _within_limits(P, cmd, jerk=False)
    assert np.max(np.abs(cmd.dq[cmd.hit_index] - plan.theta_dot)) <= HIT_VELOCITY_TOL


def test_toppra_generator_end_to_end():
    P = default_problem()
    plan = discretised_plan(P, hit_time=0.45)
    cmd = build_commands(P, plan, "toppra")
    if not cmd.made:
        pytest.fail(f"toppra found no swing: {cmd.reason}")
    assert cmd.checks["hit position"][2] and cmd.checks["hit velocity"][2]
    _within_limits(P, cmd, jerk=False)


def test_follow_through_check_catches_leaving_the_range():
    """A plan whose braking would carry joint 1 past a (narrowed) Theta_1 is flagged; with the
    follow-through constraint both planners return hits the arm can stop after."""
    P = replace(default_problem(), arm=replace(default_problem().arm, theta1_range=(-0.31, 3.571)))
    for plan in (discretised_plan(P, hit_time=0.39), solve(P, "nlp", hit_time=0.39)):
        cmd = build_commands(P, plan, "paper")
        assert cmd.checks["Theta_1 (planar)"][2] is False and not cmd.ok
    Q = P.with_settings(brake=True)
    for plan in (discretised_plan(Q, hit_time=0.39), solve(Q, "nlp", hit_time=0.39)):
        assert plan.ok
        cmd = build_commands(Q, plan, "paper")
        assert cmd.checks["Theta_1 (planar)"][2] is True


@pytest.mark.parametrize("fmt", ["csv", "json", "npz"])
def test_round_trip(tmp_path, default_commands, fmt):
    P, plan, cmd = default_commands
    content = render(P, plan, cmd, fmt)
    path = tmp_path / f"x.{fmt}"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    d = read(path)
    m = d["meta"]
    assert m["generator"] == "ruckig" and m["rate"] == 500.0 and m["ok"] is True
    k = m["hit_index"]
    assert d["t"][0] == 0.0 and d["t"][k] == pytest.approx(m["hit_time"], abs=1e-6)
    assert np.allclose(np.diff(d["t"]), 0.002, atol=1e-6)
    # WAM joint 2 = theta1 - pi/2, joint 4 = theta2 (Table I's ranges); joints 1 and 3 held
    assert d["q"][k, 1] == pytest.approx(plan.theta[0] - math.pi / 2, abs=HIT_POSITION_TOL)
    assert d["q"][k, 3] == pytest.approx(plan.theta[1], abs=HIT_POSITION_TOL)
    assert d["dq"][k, 1] == pytest.approx(plan.theta_dot[0], abs=HIT_VELOCITY_TOL)
    assert d["dq"][k, 3] == pytest.approx(plan.theta_dot[1], abs=HIT_VELOCITY_TOL)
    assert np.all(d["q"][:, 0] == 0.0) and np.all(d["q"][:, 2] == 0.0)
    assert m["peak_bat_tip_speed"] > 1.0   # above the WAM safety default: reported
    if fmt == "json":
        doc = json.loads(content)
        assert doc["joint_names"] == ["wam_j1", "wam_j2", "wam_j3", "wam_j4"]
        assert set(doc["points"][0]) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}


@pytest.mark.parametrize("fmt", ["csv", "json", "npz"])
def test_every_export_carries_the_feed_forward_torques(tmp_path, default_commands, fmt):
    """Bug caught: CSV and JSON exports without the feed-forward torques the NPZ and the bag carry
    (issue 19), or with them on the wrong WAM joints or with the wrong sign.

    effort = (0, s2 tau1, 0, s4 tau2) with the planar inverse-dynamics torques and the signs of
    the file's own joint map; and, independently of the map, the power: tau . qdot in WAM
    coordinates equals it in planar coordinates on every row (a torque maps as a rate does). The
    CSV writes 9 significant digits (5e-9 relative), so its torques agree to 1e-8 of the peak
    torque and its power to 1e-8 of the largest sum of |tau qdot|; the JSON and NPZ keep every
    bit (tolerance 0)."""
    P, plan, cmd = default_commands
    content = render(P, plan, cmd, fmt)
    path = tmp_path / f"x.{fmt}"
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    d = read(path)
    if fmt == "csv":
        assert content.splitlines()[1] == ",".join(
            ["t", "q1", "q2", "q3", "q4", "dq1", "dq2", "dq3", "dq4", "ddq1", "ddq2", "ddq3", "ddq4",
             "tau1", "tau2", "tau3", "tau4"])
    if fmt == "json":
        assert all(len(p["effort"]) == 4 for p in json.loads(content)["points"])
    effort, jmap = d["effort"], d["meta"]["joint_map"]
    s2, s4 = jmap["joint2"]["sign"], jmap["joint4"]["sign"]
    peak = np.max(np.abs(cmd.torque))
    assert peak > 1.0                      # a swing, not a resting arm: the check has torques to compare
    tol = 1e-8 * peak if fmt == "csv" else 0.0
    assert effort.shape == (len(cmd.t), 4)
    assert np.all(effort[:, [0, 2]] == 0.0)
    np.testing.assert_allclose(effort[:, 1], s2 * cmd.torque[:, 0], rtol=0, atol=tol)
    np.testing.assert_allclose(effort[:, 3], s4 * cmd.torque[:, 1], rtol=0, atol=tol)
    power_planar = np.sum(cmd.torque * cmd.dq, axis=1)
    power_wam = np.sum(effort * d["dq"], axis=1)
    # CSV: each factor off by at most 5e-9 of itself, so each product by 1e-8 of itself
    terms = np.max(np.sum(np.abs(cmd.torque * cmd.dq), axis=1))
    np.testing.assert_allclose(power_wam, power_planar, rtol=0, atol=1e-8 * terms if fmt == "csv" else 0.0)
    assert np.max(np.abs(effort[:, 1])) == pytest.approx(d["meta"]["peak_torque"][0], rel=1e-8)
