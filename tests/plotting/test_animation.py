"""Animations (bat-opt solve/simulate --animate): the written clip's timing, that the arm and the
object move as the plan and the physics say, and the command line's refusals before any work.

Headless (the Agg backend); clips are drawn at a small dpi to keep the file fast."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from PIL import Image

from bat_opt import default_problem, solve
from bat_opt.plotting import animation
from bat_opt.trajectory.commands import build_commands

#: the documented timing (docs/animations.md, --help): 25 frames per second, 5x slower than real time
DOC_FPS, DOC_SLOWDOWN, DOC_TAIL = 25, 5, 0.1
SMALL_DPI = 30
ORANGE = np.array([255, 127, 14])     # tab:orange, the bat

from conftest import run_quiet


@pytest.fixture(scope="module")
def default():
    P = default_problem()
    plan = solve(P, "discretised")
    assert plan.ok
    cmd = build_commands(P, plan, "ruckig")
    assert cmd.made
    return P, plan, cmd


cli = run_quiet


@pytest.fixture(scope="module")
def solve_gif(tmp_path_factory):
    """``bat-opt solve --animate clip.gif`` on the default problem, at a small dpi."""
    d = tmp_path_factory.mktemp("solve")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(animation, "DPI", SMALL_DPI)
        code, out, err = cli("solve", "--animate", d / "clip.gif")
    return d, code, out, err


def frames_rgb(path):
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB"), dtype=int))
    return out


def test_the_documented_timing_is_the_code_and_the_help():
    """Bug caught: --help or docs/animations.md promising another frame rate or slow-motion factor than
    the clip is made with (the CLI states them without importing matplotlib)."""
    from bat_opt.cli import build_parser

    assert (animation.FPS, animation.SLOWDOWN, animation.TAIL) == (DOC_FPS, DOC_SLOWDOWN, DOC_TAIL)
    assert animation.MAX_SPAN * animation.SLOWDOWN == 10.0
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in ("solve", "simulate"):
        text = " ".join(sub.choices[name].format_help().split())
        assert f"{DOC_FPS} fps, {DOC_SLOWDOWN}x slower than real time" in text, name
        assert "at most 2 s of real time (10 s of clip)" in text, name


def test_solve_animate_writes_a_gif_with_the_documented_frames(solve_gif, default):
    """Bug caught: a clip with another frame count or frame delay than documented (30 fps
    becomes 30 ms frames in a GIF, whose delays are whole centiseconds; a clip that stops
    before the object reaches the target or runs on forever), or a temporary file left behind."""
    d, code, out, err = solve_gif
    P, plan, cmd = default
    assert code == 0, err
    path = d / "clip.gif"
    assert f"animation {path} (" in out and "ruckig swing" in out
    span = max(plan.t_hit + plan.flight_time, cmd.brake_end) + DOC_TAIL
    expected = math.floor(span * DOC_FPS * DOC_SLOWDOWN + 1e-9) + 1
    im = Image.open(path)
    assert im.format == "GIF"
    assert im.n_frames == expected
    assert im.info["duration"] == 1000 / DOC_FPS
    assert f"{expected} frames at {DOC_FPS} fps" in out
    assert sorted(p.name for p in d.iterdir()) == ["clip.gif"]


def test_the_bat_moves_in_the_written_clip(solve_gif, default):
    """Bug caught: an animation whose frames all show the arm at rest (the joint trajectory
    not sampled, or the frames drawn from a stale figure): the bat's orange pixels at the hit
    are not those of the first frame."""
    d, code, _, err = solve_gif
    _, plan, _ = default
    assert code == 0, err
    frames = frames_rgb(d / "clip.gif")
    k_hit = int(round(plan.t_hit * DOC_FPS * DOC_SLOWDOWN))
    masks = [np.abs(f - ORANGE).sum(axis=-1) < 60 for f in (frames[0], frames[k_hit])]
    assert masks[0].sum() > 5 and masks[1].sum() > 5
    moved = np.logical_xor(*masks).sum()
    assert moved > 0.5 * max(masks[0].sum(), masks[1].sum())


def test_the_object_flies_the_post_impact_flight_after_the_hit(default):
    """Bug caught: the outgoing object drawn on the incoming parabola, from the pre-impact
    velocity, without its post-impact spin, or from t = 0 instead of t_hit; and the arm not on
    its commanded trajectory."""
    P, plan, cmd = default
    anim = animation.animate_plan(P, plan, cmd, dpi=SMALL_DPI)
    t = anim.times
    assert t[0] == 0.0 and t[-1] > plan.t_hit + plan.flight_time
    np.testing.assert_allclose(np.diff(t), 1.0 / (DOC_FPS * DOC_SLOWDOWN))
    g = P.model.gravity
    xh, yh, _, _, ah, _ = (float(v) for v in P.flight.at(plan.t_hit))
    (vx, vy), w = plan.object_velocity_after, plan.object_angular_velocity_after
    body = np.asarray(P.object.shape.outline(), float)
    for k in (len(t) - 1, len(t) - 12):
        anim.draw(k)
        dt = t[k] - plan.t_hit
        centre = np.array([xh + vx * dt, yh + vy * dt - 0.5 * g * dt * dt])
        np.testing.assert_allclose(np.ravel(anim.artists["object_centre"].get_xydata()), centre, atol=1e-9)
        c, s = math.cos(ah + w * dt), math.sin(ah + w * dt)
        outline = centre + body @ np.array([[c, s], [-s, c]])
        np.testing.assert_allclose(anim.artists["object"].get_xydata(), outline, atol=1e-9)
        assert anim.artists["object"].get_gid() == "object"
    # before the hit: the problem's own flight; the arm on the commands at the control ticks
    k = int(plan.t_hit * DOC_FPS * DOC_SLOWDOWN) - 5
    anim.draw(k)
    x, y = (float(v) for v in P.flight.at(t[k])[:2])
    np.testing.assert_allclose(np.ravel(anim.artists["object_centre"].get_xydata()), (x, y), atol=1e-12)
    q = np.array([np.interp(t[k], cmd.t + cmd.t0, cmd.q[:, j]) for j in range(2)])
    from bat_opt.model.arm import bat_point

    tip = bat_point(P.arm, *q, P.arm.l2 + P.arm.lb)
    np.testing.assert_allclose(anim.artists["arm_bat"].get_xydata()[-1], np.ravel(tip), atol=1e-12)


# --- simulate --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def loop():
    from bat_opt.sim.closed_loop import LoopSettings, simulate

    P = default_problem()
    outs, hand = simulate(P, 2, 0, LoopSettings(mode="plan-once"), progress=False)
    return P, outs, hand


def test_a_throw_with_a_hit_flies_to_its_recorded_target_error(loop):
    """Bug caught: the animated throw's outgoing flight not the truth's (drag-free, from the
    commanded instead of the executed hit, or from the wrong time): its closest approach to
    the target must be the target error the closed loop recorded for the throw."""
    P, outs, hand = loop
    hit = [o for o in outs if o.planned and o.touched]
    assert hit, [o.reason for o in outs]
    o = hit[0]
    m = animation.throw_motion(P, o, hand[o.index])
    assert m.t_hit == pytest.approx(o.t_hit, abs=0.02) and m.swing_start < o.t_hit
    ts = np.linspace(m.t_hit, m.t_end, 4001)
    xy = m.object_at(ts)[:, :2]
    d = np.hypot(*(xy - np.asarray(P.task.target)).T)
    assert d.min() == pytest.approx(o.target_error, abs=1e-3)
    # the arm: at rest until the swing starts, at the executed pose at the hit
    np.testing.assert_allclose(m.arm_at([0.0])[0], P.task.initial_pose)
    np.testing.assert_allclose(m.arm_at([o.t_hit])[0], o.executed[0], atol=1e-12)


def test_the_simulation_plot_shows_the_flight_after_the_hit_with_axis_labels(loop):
    """Bug caught: the right panel of simulate --plot without units on its axes, or showing
    only the incoming flight (or an outgoing one that does not reach the recorded miss)."""
    from bat_opt.plotting import plot_simulation

    P, outs, hand = loop
    ax2 = plot_simulation(P, {"plan-once": outs}, hand).axes[1]
    assert ax2.get_xlabel() == "x [m]" and ax2.get_ylabel() == "y [m]"
    pick = next(o for o in outs if o.planned)
    after = next(a for a in ax2.get_lines() if a.get_gid() == "truth_after").get_xydata()
    hit = np.array([float(v) for v in hand[pick.index].flight().at(pick.t_hit)[:2]])
    assert np.hypot(*(after[0] - hit)) < 0.02
    if pick.touched:
        d = np.hypot(*(after - np.asarray(P.task.target)).T)
        assert d.min() == pytest.approx(pick.target_error, abs=1e-3)


def test_simulate_animates_the_chosen_throw(tmp_path, monkeypatch):
    """Bug caught: --throw ignored or off by one (0-based), or a throw without a plan failing to
    animate (the object must still fly past)."""
    monkeypatch.setattr(animation, "DPI", SMALL_DPI)
    path = tmp_path / "throw.gif"
    code, out, err = cli("simulate", "--throws", "2", "--seed", "0", "--mode", "plan-once", "--throw", "1",
                         "--animate", path)
    assert code == 0, err
    assert f"animation {path} (" in out and "throw 1 (plan-once)" in out
    im = Image.open(path)
    assert im.n_frames > 10 and im.info["duration"] == 1000 / DOC_FPS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["throw.gif"]


# --- refusals, before any work ----------------------------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["simulate", "--throws", "2", "--throw", "2", "--animate", "{tmp}/a.gif"],
     "--throw 2: must be in [0, 1] (0-based, one of the --throws 2 throws)"),
    (["simulate", "--throws", "2", "--throw", "-1", "--animate", "{tmp}/a.gif"], "--throw -1: must be in [0, 1]"),
    (["simulate", "--throws", "2", "--throw", "0"], "--throw 0: applies to --animate only"),
    (["solve", "--animate", "{tmp}/a.avi"], "--animate {tmp}/a.avi: unknown animation format 'avi'; use .gif"),
    (["solve", "--animate", "{tmp}/a"], "unknown animation format '(no extension)'"),
    (["simulate", "--throws", "2", "--animate", "{tmp}/a.png"],
     "--animate {tmp}/a.png: unknown animation format 'png'"),
    (["solve", "--animate", "{tmp}"], "--animate {tmp}: is a directory"),
    (["solve", "--animate", "{tmp}/a.mp4"], "--animate {tmp}/a.mp4: an MP4 needs ffmpeg, which is not on the PATH"),
    (["simulate", "--throws", "2", "--animate", "{tmp}/a.mp4"], "an MP4 needs ffmpeg"),
])
def test_bad_throws_and_files_exit_2_with_one_line(tmp_path, monkeypatch, argv, words):
    """Bug caught: a bad --throw or animation file found only after the planning or the whole
    simulation ran (or as a traceback), and an MP4 promised without ffmpeg."""
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    code, out, err = cli(*[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2
    assert words.replace("{tmp}", str(tmp_path)) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and out == ""
    assert list(tmp_path.iterdir()) == []


def test_a_failed_animation_write_leaves_the_old_file_and_no_temporary(tmp_path):
    """Bug caught: a full disk half-way through the frames leaving a truncated clip in place of
    the old one, or the temporary file behind."""
    from bat_opt.cli.common import UsageError
    from bat_opt.cli.solve import save_animation

    target = tmp_path / "clip.gif"
    target.write_bytes(b"old clip")

    class FullDisk:
        times = np.zeros(3)

        def save(self, path, writer=None):
            assert str(path).endswith(".gif")      # the writer tells the format from the extension
            with open(path, "wb") as f:
                f.write(b"GIF89a half")
            raise OSError(28, "No space left on device")

    with pytest.raises(UsageError, match=r"--animate .*clip.gif: cannot write \(No space left on device\)"):
        save_animation(FullDisk(), target)
    assert target.read_bytes() == b"old clip"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.gif"]


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on the PATH")
def test_solve_animate_writes_an_mp4_with_ffmpeg(tmp_path, monkeypatch):
    """Bug caught: the MP4 branch broken where ffmpeg exists (odd frame sizes, a wrong writer)."""
    monkeypatch.setattr(animation, "DPI", SMALL_DPI)
    code, out, err = cli("solve", "--animate", tmp_path / "clip.mp4")
    assert code == 0, err
    assert (tmp_path / "clip.mp4").read_bytes()[4:8] == b"ftyp"


def test_solve_animate_says_which_swing_it_drew(tmp_path, monkeypatch):
    """Bug caught: a plan whose swing does not fit Ruckig (the NLP's plan for the paper's (29) on
    the default problem) animated with no arm motion or a crash instead of the paper swing, or
    without saying which swing was drawn."""
    import bat_opt.cli.solve as solve_cli

    drawn = []
    monkeypatch.setattr(solve_cli, "save_animation",
                        lambda anim, path: drawn.append(anim) or f"animation {path}")
    code, out, err = cli("solve", "--planner", "nlp", "--animate", tmp_path / "clip.gif")
    assert code == 0, err
    assert f"animation {tmp_path / 'clip.gif'}; paper swing" in out
    assert "note      the animation follows the paper swing: ruckig cannot make the plan's swing" in out
    m = drawn[0].motion
    assert m.swing_start < m.t_hit and not np.allclose(m.arm_at([m.t_hit])[0], m.arm_at([0.0])[0])
