"""The figures of bat_opt.plotting: the right artists in the right places, and they save."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
from matplotlib.figure import Figure

from bat_opt import default_problem, plotting
from bat_opt.model.arm import bat_point
from bat_opt.planners.discretised import evaluate, plan
from bat_opt.plan import Status
from bat_opt.plotting import plot_batting, plot_poses
from bat_opt.model.flight import FreeFlight

from conftest import EXAMPLES, assert_png_drawn


@pytest.fixture(scope="module")
def problem():
    return default_problem()


@pytest.fixture(scope="module")
def good(problem):
    p = plan(problem)
    assert p.ok
    return p


def by_gid(ax, gid):
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, f"{gid}: {len(found)} artists"
    return found[0]


def has_gid(ax, gid):
    return any(a.get_gid() == gid for a in ax.get_children())


def xy(line):
    return np.column_stack([np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)])


# --- plot_batting ----------------------------------------------------------------------------

def test_batting_arm_and_bat(problem, good):
    fig = plot_batting(problem, good)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    th1, th2 = good.theta
    arm = problem.arm
    pts = xy(by_gid(ax, "arm"))
    np.testing.assert_allclose(pts[0], (0.0, 0.0), atol=1e-12)                       # J1
    np.testing.assert_allclose(pts[1], bat_point(arm, th1, th2, 0.0), atol=1e-12)    # J2
    np.testing.assert_allclose(pts[-1], bat_point(arm, th1, th2, arm.l2), atol=1e-12)
    bat = xy(by_gid(ax, "arm_bat"))
    np.testing.assert_allclose(bat[0], bat_point(arm, th1, th2, arm.l2), atol=1e-12)
    np.testing.assert_allclose(bat[-1], bat_point(arm, th1, th2, arm.l2 + arm.lb), atol=1e-12)
    assert by_gid(ax, "arm_bat").get_linewidth() > by_gid(ax, "arm").get_linewidth()
    assert by_gid(ax, "arm_bat").get_color() != by_gid(ax, "arm").get_color()
    # the initial pose, faintly
    q0 = problem.task.initial_pose
    init = by_gid(ax, "initial_pose_bat")
    np.testing.assert_allclose(xy(init)[-1], bat_point(arm, *q0, arm.l2 + arm.lb), atol=1e-12)
    assert init.get_alpha() < 1


def test_batting_trajectories_target_and_contact(problem, good):
    ax = plot_batting(problem, good).axes[0]
    d = np.asarray(problem.task.target)
    target = by_gid(ax, "target")
    np.testing.assert_allclose(xy(target), [d])
    assert target.get_marker() == "x"
    x0, y0 = problem.flight.position
    xh, yh, _, _, angh, _ = (float(v) for v in problem.flight.at(good.t_hit))
    inc = xy(by_gid(ax, "incoming"))
    np.testing.assert_allclose(inc[0], (x0, y0))
    np.testing.assert_allclose(inc[-1], (xh, yh), atol=1e-12)
    out = xy(by_gid(ax, "outgoing"))
    np.testing.assert_allclose(out[0], (xh, yh), atol=1e-12)
    assert np.hypot(*(out[-1] - d)) <= good.target_error + 1e-9   # ends at the closest approach
    # the object outline at impact is centred on the object's centre
    obj = xy(by_gid(ax, "object"))
    np.testing.assert_allclose(obj[:-1].mean(axis=0), (xh, yh), atol=1e-3)
    # the contact point lies on that outline, the normal arrow starts there
    p = np.asarray(good.contact_point)
    np.testing.assert_allclose(xy(by_gid(ax, "contact")), [p])
    assert np.min(np.hypot(*(obj - p).T)) < 5e-3
    arrow = by_gid(ax, "normal")
    np.testing.assert_allclose(arrow.xyann, p)
    np.testing.assert_allclose(np.subtract(arrow.xy, p) / np.hypot(*np.subtract(arrow.xy, p)),
                               good.contact_normal, atol=1e-9)
    assert ax.get_aspect() == 1.0
    assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
    title = ax.get_title()
    assert good.planner in title and f"{good.t_hit:.3f}" in title and f"{good.energy:.3f}" in title
    assert "target error" in title


def test_batting_infeasible(problem):
    early = problem.with_task(hit_time=0.1)
    bad = plan(early)
    assert not bad.ok and bad.status is Status.OUT_OF_REACH
    ax = plot_batting(early, bad).axes[0]
    assert bad.status.value in ax.get_title()
    assert bad.reason.split()[0] in ax.get_title()
    np.testing.assert_allclose(xy(by_gid(ax, "target")), [problem.task.target])
    inc = xy(by_gid(ax, "incoming"))
    np.testing.assert_allclose(inc[-1], problem.flight.at(0.1)[:2], atol=1e-12)
    assert not has_gid(ax, "arm") and not has_gid(ax, "outgoing") and not has_gid(ax, "contact")
    assert has_gid(ax, "initial_pose")


def test_batting_never_in_reach(problem):
    far = problem.with_flight(FreeFlight((5.0, 3.0), (1.0, 0.0), g=problem.model.gravity))
    bad = plan(far)
    assert bad.status is Status.OUT_OF_REACH
    ax = plot_batting(far, bad).axes[0]
    assert len(xy(by_gid(ax, "incoming"))) > 10
    assert "never comes within reach" in ax.get_title()


def test_batting_check_failed_shows_rejected_pose(problem, good):
    rejected = dataclasses.replace(good, status=Status.CHECK_FAILED, reason="failed checks: target error by 0.1")
    ax = plot_batting(problem, rejected).axes[0]
    assert "failed checks" in ax.get_title()
    arm = by_gid(ax, "arm")
    assert arm.get_alpha() < 1
    assert not has_gid(ax, "outgoing")


def test_batting_nan_fields_do_not_crash(problem, good):
    odd = good.replaced(energy=float("nan"), target_error=float("nan"))
    assert "n/a" in plot_batting(problem, odd).axes[0].get_title()


# --- plot_poses ------------------------------------------------------------------------------

TIMES = np.linspace(0.2, 0.53, 12)


@pytest.fixture(scope="module")
def poses_fig(problem):
    return plot_poses(problem, TIMES)


def unique_poses(problem, times):
    st = evaluate(problem, times, branches=("standard", "mirrored"), velocities=False)
    key = np.stack([st.ti, st.branch, np.round(st.theta1, 9), np.round(st.theta2, 9)], axis=-1)
    return st, np.unique(key, axis=0)


def test_poses_axes_and_points(problem, poses_fig):
    fig = poses_fig
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3          # poses, objects, colour bar
    ax, ax2, cbar = fig.axes
    assert "hit time" in cbar.get_ylabel()
    assert "theta_1" in ax.get_xlabel() and "theta_2" in ax.get_ylabel()
    st, keys = unique_poses(problem, TIMES)
    std, mir = by_gid(ax, "poses_standard"), by_gid(ax, "poses_mirrored")
    for sc, bi in ((std, 0), (mir, 1)):
        want = keys[keys[:, 1] == bi]
        got = sc.get_offsets()
        assert len(got) == len(want) > 0
        np.testing.assert_allclose(np.sort(got[:, 0]), np.sort(want[:, 2]), atol=1e-8)
        # coloured by hit time
        np.testing.assert_allclose(np.sort(sc.get_array()), np.sort(TIMES[want[:, 0].astype(int)]))
    lo, hi = problem.arm.theta2_limits("mirrored")
    assert np.all((mir.get_offsets()[:, 1] >= lo - 1e-9) & (mir.get_offsets()[:, 1] <= hi + 1e-9))
    np.testing.assert_allclose(xy(by_gid(ax, "initial_pose")), [problem.task.initial_pose])


def test_poses_object_outlines_and_contacts(problem, poses_fig):
    ax2 = poses_fig.axes[1]
    outlines = [a for a in ax2.get_children() if str(a.get_gid()).startswith("outline_")]
    assert len(outlines) == 4
    st, _ = unique_poses(problem, TIMES)
    for ln in outlines:
        k = int(ln.get_gid().split("_")[1])
        x, y = (float(v) for v in problem.flight.at(TIMES[k])[:2])
        np.testing.assert_allclose(xy(ln)[:-1].mean(axis=0), (x, y), atol=1e-3)
        pts = by_gid(ax2, f"contacts_{k}").get_offsets()
        assert len(pts) > 0
        # every contact point is a feasible pose's contact at that time, on the outline
        cand = np.column_stack([st.px[st.ti == k], st.py[st.ti == k]])
        assert np.all(np.min(np.hypot(*(pts[:, None, :] - cand[None]).transpose(2, 0, 1)), axis=1) < 1e-12)
        assert np.all(np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= problem.object.shape.bounding_radius + 1e-9)
    np.testing.assert_allclose(xy(by_gid(ax2, "target")), [problem.task.target])


def test_poses_single_axes_and_samples(problem):
    fig = plot_poses(problem, [0.39], samples=40, outlines=0)
    assert len(fig.axes) == 2          # poses and colour bar
    assert "40 contact samples" in fig.axes[0].get_title()


def test_poses_without_feasible_poses(problem):
    fig = plot_poses(problem, [0.05, 0.1])
    ax = fig.axes[0]
    assert len(by_gid(ax, "poses_standard").get_offsets()) == 0
    assert any("no feasible poses" in t.get_text() for t in ax.texts)


def test_poses_rejects_empty_times(problem):
    with pytest.raises(ValueError):
        plot_poses(problem, [])


# --- output ----------------------------------------------------------------------------------

def test_save_png(problem, good, poses_fig, tmp_path):
    """Bug caught: a figure that saves as a blank or tiny image (the PNG header alone says
    nothing about what is drawn)."""
    for name, fig in (("batting.png", plot_batting(problem, good)),
                      ("infeasible.png", plot_batting(problem, plan(problem, hit_time=0.1))),
                      ("poses.png", poses_fig)):
        path = tmp_path / name
        fig.savefig(path, dpi=80)
        assert_png_drawn(path)


def test_no_pyplot():
    src = inspect.getsource(plotting)
    assert "import pyplot" not in src and "matplotlib.pyplot" not in src and "plt." not in src
    assert "matplotlib.use(" not in src and ".show(" not in src


# --- plot_commands ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def commands(problem, good):
    from bat_opt.trajectory.commands import build_commands

    cmd = build_commands(problem, good, "ruckig")
    assert cmd.made
    return cmd


def test_commands_plot_draws_every_signal_with_its_limits(problem, good, commands, tmp_path):
    """Bug caught: a commands plot that loses a panel, draws the wrong joint's (or a truncated)
    signal, or puts the hit or the limits in the wrong place.

    Four rows (position, velocity, acceleration, torque) by two joints; each panel's curve is the
    command itself against the file's time, the limits are at Omega, Phi, the torque limits and
    Theta, and the hit is marked at the commanded hit time."""
    from bat_opt.plotting import plot_commands

    cmd, arm = commands, problem.arm
    fig = plot_commands(problem, good, cmd)
    assert isinstance(fig, Figure) and len(fig.axes) == 8
    ranges = (arm.theta1_range, problem.theta2_limits)
    limits = {"velocity": arm.omega, "acceleration": arm.phi, "torque": arm.torque}
    for j in range(2):
        for name, data in (("position", cmd.q), ("velocity", cmd.dq), ("acceleration", cmd.ddq),
                           ("torque", cmd.torque)):
            (ax,) = [a for a in fig.axes if has_gid(a, f"{name}_{j + 1}")]
            line = by_gid(ax, f"{name}_{j + 1}")
            np.testing.assert_array_equal(line.get_xdata(), cmd.t)
            np.testing.assert_array_equal(line.get_ydata(), data[:, j])
            want = ranges[j] if name == "position" else (-limits[name][j], limits[name][j])
            got = sorted(float(l.get_ydata()[0]) for l in ax.get_lines()
                         if str(l.get_gid()).startswith(f"limit_{name}_{j + 1}"))
            np.testing.assert_allclose(got, sorted(want))
            hit = by_gid(ax, "hit")
            assert float(hit.get_xdata()[0]) == pytest.approx(cmd.t_hit)
    # the hit row holds the planned hit state
    np.testing.assert_allclose(cmd.q[cmd.hit_index], good.theta, atol=1e-4)
    assert f"{cmd.peak_tip_speed:.2f} m/s" in fig.get_suptitle()
    fig.savefig(tmp_path / "cmd.png", dpi=60)
    assert_png_drawn(tmp_path / "cmd.png")


# --- plot_simulation -------------------------------------------------------------------------

def test_simulation_plot_counts_the_hits_and_shows_the_throw(tmp_path):
    """Bug caught: a simulation plot whose histogram loses throws, whose thresholds are not
    Table II's 0.1 and 0.3 m, or whose right panel shows another throw, flight or target."""
    from bat_opt import load_problem
    from bat_opt.plotting import plot_simulation
    from bat_opt.sim.closed_loop import LoopSettings, simulate

    P = load_problem(EXAMPLES / "fig8a_pingpong.toml").with_task(hit_time=None)
    outs, hand = simulate(P, 3, seed=2, settings=LoopSettings(contact="static"), progress=False)
    planned = [o for o in outs if o.planned]
    assert planned
    fig = plot_simulation(P, {"plan-once": outs}, hand)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    ax, ax2 = fig.axes
    bars = [a for a in ax.patches if a.get_gid() == "hist_plan-once"]
    finite = [o for o in planned if np.isfinite(o.target_error)]
    assert sum(b.get_height() for b in bars) == len(finite)
    vlines = sorted(float(l.get_xdata()[0]) for l in ax.get_lines())
    np.testing.assert_allclose(vlines, [0.1, 0.3])
    # the first planned throw: its true flight from the release to the hit, and the target
    pick = planned[0]
    truth = xy(by_gid(ax2, "truth"))
    np.testing.assert_allclose(truth[0], hand[pick.index].position, atol=1e-12)
    np.testing.assert_allclose(truth[-1], np.stack(hand[pick.index].flight().at(pick.t_hit))[:2], atol=1e-9)
    (target,) = [l for l in ax2.get_lines() if l.get_marker() == "x"]
    np.testing.assert_allclose(xy(target), [P.task.target])
    assert f"throw {pick.index}" in ax2.get_title() and pick.category in ax2.get_title()
    fig.savefig(tmp_path / "sim.png", dpi=80)
    assert_png_drawn(tmp_path / "sim.png")
