"""Animations: the arm swinging from rest through the hit and the follow-through, the object's
incoming and outgoing flight, the target (Figs. 6b and 7 in motion).

The clip runs at :data:`FPS` frames per second and :data:`SLOWDOWN` times slower than real time:
frame k shows real time ``t_start + k / (FPS * SLOWDOWN)``, from ``t_start`` up to ``t_end`` (at
most :data:`MAX_SPAN` seconds of real time). 25 fps because a GIF stores frame delays in whole
centiseconds (40 ms is exact; 30 fps would play at 33 fps, in 30 ms frames).

* :func:`plan_motion` -- what ``bat-opt solve`` animates: the commanded joint trajectory of a
  plan (:func:`bat_opt.trajectory.commands.build_commands`), the problem's flight up to the hit
  and the drag-free flight (11) from the plan's post-impact velocity (10) after it.
* :func:`throw_motion` -- what ``bat-opt simulate`` animates: one closed-loop throw's commanded
  swing (then the brake, or the hold), the true flight with drag up to the contact and the true
  post-impact flight (:func:`bat_opt.sim.world.bat_truth`) after it.
* :func:`animate` -- a :class:`BattingAnimation` (a matplotlib ``FuncAnimation``) of a
  :class:`Motion`; :func:`animate_plan` and :func:`animate_throw` combine the two steps.

Nothing is shown or written here: save the animation with ``anim.save(path, writer=...)``
(the command line writes it atomically).
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass

import numpy as np
from matplotlib.animation import FuncAnimation
from matplotlib.artist import Artist
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from bat_opt.model.flight import FreeFlight
from bat_opt.plan import Plan
from bat_opt.plotting.common import (C_BAT, C_IN, C_LINK, C_OBJECT, C_OUT, C_TARGET, arm_points, draw_arm, finite,
                                     fmt, incoming_end, outline_at)

#: frames per second of the clip
FPS = 25
#: the clip is this many times slower than real time (the ~0.4 s swing lasts ~2 s)
SLOWDOWN = 5
#: real time shown after the last event (closest approach to the target, arm at rest) [s]
TAIL = 0.1
#: at most this much real time per clip [s] (MAX_SPAN * SLOWDOWN = 10 s of clip)
MAX_SPAN = 2.0
#: real time shown after the hit of a throw whose bat missed the object [s]
MISS_AFTER = 0.3
#: real time shown after the object leaves the bat's reach when there is no hit [s]
NO_HIT_AFTER = 0.2
#: the largest figure [in]: 6.4 in wide, as high as the view needs (at least half the width,
#: whole even pixels, as H.264 wants), at most 4.8 in; and the default resolution [dpi]
FIGSIZE = (6.4, 4.8)
DPI = 100
#: the margins around the axes (left, right: the legend, bottom, top: the title) [in]
MARGINS = (0.65, 1.55, 0.5, 0.6)


def frame_times(t_start: float, t_end: float) -> np.ndarray:
    """Real times [s] of the frames: t_start, t_start + 1 / (FPS * SLOWDOWN), ... up to t_end
    (included when it falls on a frame), cut at t_start + MAX_SPAN."""
    span = min(float(t_end) - float(t_start), MAX_SPAN)
    n = int(math.floor(max(span, 0.0) * FPS * SLOWDOWN + 1e-9)) + 1
    return float(t_start) + np.arange(n) / (FPS * SLOWDOWN)


@dataclass(frozen=True)
class Motion:
    """What an animation draws, in real time t [s] (t = 0: planning starts, or the release).

    The arm's joint angles are ``arm_q`` (N, 2) [rad] at times ``arm_t`` (N,) [s], linearly
    interpolated and held before the first and after the last sample. The object flies
    ``flights``: pieces (t_from [s], flight), each a :class:`bat_opt.model.flight.Flight` in
    absolute time (``at(t)`` -> x, y, vx, vy, angle, omega), flown from t_from until the next
    piece's t_from; the first piece is the incoming flight (blue), the later ones the outgoing
    flight (green). ``t_hit`` is when the object leaves the bat (NaN: no hit), ``swing_start``
    when the arm leaves rest (NaN: it stays).
    """

    arm_t: np.ndarray
    arm_q: np.ndarray
    flights: tuple
    t_start: float
    t_end: float
    t_hit: float = math.nan
    swing_start: float = math.nan
    title: str = ""

    def times(self) -> np.ndarray:
        """The frames' real times [s] (:func:`frame_times`)."""
        return frame_times(self.t_start, self.t_end)

    def arm_at(self, t) -> np.ndarray:
        """Joint angles (len(t), 2) [rad] at real times t [s]."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.column_stack([np.interp(t, self.arm_t, self.arm_q[:, j]) for j in range(2)])

    def object_at(self, t) -> np.ndarray:
        """Object states (len(t), 6) (x, y, vx, vy, angle, omega) [SI] at real times t [s],
        each from the flight piece in force then."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.full((t.size, 6), np.nan)
        starts = [float(s) for s, _ in self.flights] + [math.inf]
        for i, (_, flight) in enumerate(self.flights):
            m = (t < starts[i + 1]) if i == 0 else ((t >= starts[i]) & (t < starts[i + 1]))
            if m.any():
                out[m] = np.column_stack([np.broadcast_to(np.asarray(v, float), (int(m.sum()),))
                                          for v in flight.at(t[m])])
        return out


def _hold_arm(q, t0=0.0):
    q = np.asarray(q, dtype=float)
    return np.array([t0]), q.reshape(1, 2)


def plan_motion(problem, plan: Plan, cmd=None) -> Motion:
    """The motion of ``bat-opt solve``'s plan: the arm follows ``cmd`` (a made
    :class:`bat_opt.trajectory.commands.Commands`: rest, swing, hit, follow-through, at the
    control rate; None: the arm stays at its initial pose), the object flies ``problem.flight``
    until the hit and then the drag-free (11) from its state at t_hit with the plan's
    object_velocity_after and object_angular_velocity_after.

    The clip runs from t = 0 to :data:`TAIL` after the later of the closest approach to the
    target (t_hit + flight_time) and the arm's return to rest; without a plan (or a post-impact
    velocity), to :data:`NO_HIT_AFTER` after the object leaves the bat's reach (or, if it never
    comes within reach, after :func:`bat_opt.plotting.common.incoming_end`).
    """
    P = problem
    if cmd is not None and getattr(cmd, "made", False):
        arm_t, arm_q = np.asarray(cmd.t, float) + float(cmd.t0), np.asarray(cmd.q, float)
        swing_start, arm_end = float(cmd.swing_start), float(cmd.brake_end)
        what = f"{cmd.generator} swing"
    else:
        arm_t, arm_q = _hold_arm(P.task.initial_pose)
        swing_start, arm_end = math.nan, 0.0
        what = "no swing: the arm stays at rest"
    V, w = plan.object_velocity_after, plan.object_angular_velocity_after
    hit = bool(plan.ok) and finite(plan.t_hit, *V, w, plan.flight_time)
    if hit:
        t_hit = float(plan.t_hit)
        x, y, _, _, a, _ = (float(v) for v in P.flight.at(t_hit))
        after = FreeFlight.through((x, y, float(V[0]), float(V[1]), a, float(w)), t_hit, P.model.gravity)
        flights = ((0.0, P.flight), (t_hit, after))
        t_end = max(t_hit + float(plan.flight_time), arm_end) + TAIL
        title = f"{plan.planner}: hit at t = {fmt(t_hit)} s, {what}"
    else:
        t_hit = math.nan
        flights = ((0.0, P.flight),)
        window = P.reach_window()
        t_end = max(window[1] if window is not None else incoming_end(P, plan), arm_end) + NO_HIT_AFTER
        status = getattr(plan.status, "value", str(plan.status))
        title = f"{plan.planner}: no feasible hit ({status})" if not plan.ok else f"{plan.planner}: {what}"
    return Motion(arm_t, arm_q, flights, 0.0, t_end, t_hit, swing_start, title)


def throw_motion(problem, outcome, throw, contact: str = "sweep", mode: str = "") -> Motion:
    """The motion of one closed-loop throw (``bat-opt simulate``).

    ``outcome`` is the throw's :class:`bat_opt.sim.closed_loop.ThrowOutcome`, ``throw`` its
    :class:`bat_opt.sim.world.HandThrow`, ``contact`` the loop's contact model. The arm rests at
    the initial pose until the commanded swing starts, follows the swing's samples
    (``outcome.swing``, interpolated) to the hit, and then brakes to rest with Ruckig from the
    executed hit state (the impact's post-impact joint rates when the bat touched the object:
    :func:`bat_opt.model.arm.joint_velocity_after`), or holds the executed pose if Ruckig
    cannot brake. The object flies the throw's true flight with drag; when the bat touched it,
    from the contact on the true post-impact flight, recomputed with
    :func:`bat_opt.sim.world.bat_truth` from the true state at the hit and the executed arm
    state, as :func:`bat_opt.sim.closed_loop.run_throw` does. A throw without a plan: the arm
    stays, the object flies past. The clip runs from the release (t = 0) to :data:`TAIL` after
    the closest approach to the target (:data:`MISS_AFTER` after the hit for a miss,
    :data:`NO_HIT_AFTER` after leaving the bat's reach without a plan) or the arm's rest.
    """
    from bat_opt.model.arm import joint_velocity_after
    from bat_opt.model.flight import reach_window
    from bat_opt.plotting.simulation import true_hit
    from bat_opt.trajectory.base import Limits
    from bat_opt.trajectory.ruckig_swing import ruckig_brake

    P, o = problem, outcome
    truth = throw.flight()
    label = f"throw {o.index}" + (f" ({mode})" if mode else "")
    swing = None if o.swing is None else np.asarray(o.swing, dtype=float)
    hit = true_hit(P, o, throw, contact) if swing is not None and len(swing) else None
    if hit is None:
        window = reach_window(truth, P.reach_radius, horizon=3.0)
        t_end = (window[1] if window is not None else 1.0) + NO_HIT_AFTER
        arm_t, arm_q = _hold_arm(P.task.initial_pose)
        why = o.reason or "no plan"
        return Motion(arm_t, arm_q, ((0.0, truth),), 0.0, t_end, math.nan, math.nan,
                      f"{label}: {o.category}: {why}")
    res, t_c, after = hit
    t_hit = float(o.t_hit)
    theta, theta_dot = o.executed
    rest = np.asarray(P.task.initial_pose, float)
    arm_t = np.concatenate([[0.0], swing[:, 0]]) if swing[0, 0] > 0 else swing[:, 0].copy()
    arm_q = np.vstack([rest, swing[:, 1:3]]) if swing[0, 0] > 0 else swing[:, 1:3].copy()
    arm_q[-1] = theta      # the hit sample: the executed pose (the commanded swing ends in the commanded one)
    if after is not None:
        sim = res.sim
        rates = joint_velocity_after(P.arm, *res.theta, *res.theta_dot, sim.a, *sim.contact_normal, sim.impulse)
        flights = ((0.0, truth), (t_c, after))
        t_obj = t_c + float(res.closest_time) if math.isfinite(res.closest_time) else t_c + MISS_AFTER
        t_hit_shown = t_c
    else:
        rates = theta_dot
        flights = ((0.0, truth),)
        t_obj, t_hit_shown = t_hit + MISS_AFTER, math.nan
    brake, _ = ruckig_brake(t_hit, theta, tuple(float(v) for v in rates), Limits.of(P.arm))
    if brake is not None:
        tb = np.linspace(t_hit, brake.end, max(int(math.ceil((brake.end - t_hit) * 500)), 2))[1:]
        arm_t = np.concatenate([arm_t, tb])
        arm_q = np.vstack([arm_q, brake.sample(tb)[0]])
        arm_end = brake.end
    else:
        arm_end = t_hit
    t_end = max(t_obj, arm_end) + TAIL
    result = (f"{o.category}, {fmt(o.target_error * 100, '.1f')} cm from the target" if after is not None
              else f"{o.category}")
    return Motion(arm_t, arm_q, flights, 0.0, t_end, t_hit_shown, float(swing[0, 0]),
                  f"{label}: planned at t = {fmt(o.t_plan)} s, hit at {fmt(t_hit)} s: {result}")


class BattingAnimation(FuncAnimation):
    """A ``FuncAnimation`` of a :class:`Motion` on a fixed view. ``times`` holds the frames'
    real times [s], ``motion`` the motion, ``draw(k)`` draws frame k (returns the moving
    artists); the moving artists have gids ``arm``, ``arm_bat``, ``object``, ``object_fill``,
    ``object_centre``, ``incoming_trail``, ``outgoing_trail`` and ``clock``."""

    def __init__(self, fig, problem, motion: Motion, artists: dict, times, states, qs):
        self.problem, self.motion, self.artists = problem, motion, artists
        self.times, self._states, self._q = times, states, qs
        self._hit_xy = (tuple(float(v) for v in motion.object_at([motion.t_hit])[0][:2])
                        if math.isfinite(motion.t_hit) else None)
        super().__init__(fig, self.draw, frames=len(times), interval=1000.0 / FPS, blit=False,
                         cache_frame_data=False, repeat=False)
        # animate() draws the first frame: an animation built to be inspected (or saved later)
        # is not the pyplot mistake matplotlib's "deleted without rendering anything" warns of
        self._draw_was_started = True

    def save(self, filename, writer=None, fps=None, dpi=None, **kwargs):
        """``FuncAnimation.save`` at the figure's own dpi, that of the cached background (``dpi``
        is ignored: choose it in :func:`animate`)."""
        return super().save(filename, writer, fps, self._fig.dpi, **kwargs)

    def draw(self, k: int):
        """Draw frame k: the arm, the object's outline, centre and trails, and the clock."""
        P, M, A = self.problem, self.motion, self.artists
        t = float(self.times[k])
        j1, j2, near, far = arm_points(P.arm, *self._q[k])
        A["arm"].set_data([j1[0], j2[0], near[0]], [j1[1], j2[1], near[1]])
        A["arm_bat"].set_data([near[0], far[0]], [near[1], far[1]])
        x, y, _, _, ang, _ = self._states[k]
        ox, oy = outline_at(P, x, y, ang)
        A["object"].set_data(ox, oy)
        A["object_fill"].set_xy(np.column_stack([ox, oy]))
        A["object_centre"].set_data([x], [y])
        upto = self.times[: k + 1]
        xs, ys = self._states[: k + 1, 0], self._states[: k + 1, 1]
        before = upto < M.t_hit if math.isfinite(M.t_hit) else np.ones(len(upto), bool)
        # the outgoing trail starts where the incoming one ends (the object at the hit)
        inc = np.flatnonzero(before)
        out = np.flatnonzero(~before)
        A["incoming_trail"].set_data(xs[inc], ys[inc])
        if out.size:
            hx, hy = self._hit_xy
            A["outgoing_trail"].set_data(np.r_[hx, xs[out]], np.r_[hy, ys[out]])
        else:
            A["outgoing_trail"].set_data([], [])
        if math.isfinite(M.swing_start) and t >= M.swing_start:
            phase = "swing" if not math.isfinite(M.t_hit) or t < M.t_hit else "after the hit"
        else:
            phase = "at rest"
        A["clock"].set_text(f"t = {t:.3f} s ({phase}); {SLOWDOWN}x slower than real time")
        return list(A.values())


def animate(problem, motion: Motion, *, dpi: float | None = None) -> BattingAnimation:
    """A :class:`BattingAnimation` of ``motion`` (:data:`FPS` fps, :data:`SLOWDOWN` x slow
    motion, :data:`FIGSIZE` at ``dpi``, default :data:`DPI`): J1, the initial pose faintly, the
    target d, the object's whole incoming (blue) and outgoing (green) path faintly and its trail
    solid, the arm and bat moving, the object's outline rotating, and a clock. The view is fixed
    (every frame's arm and object inside it). Never shown or saved here."""
    P, M = problem, motion
    times = M.times()
    qs = M.arm_at(times)
    states = M.object_at(times)
    dpi = float(dpi or DPI)
    # a fixed view around everything that moves, and a figure as high as the view needs
    dx, dy = (float(v) for v in P.task.target)
    pts = [np.zeros((1, 2)), np.array([[dx, dy]])]
    pts += [np.array(arm_points(P.arm, *q)) for q in qs]
    r = float(P.object.shape.bounding_radius)
    good = np.isfinite(states[:, 0]) & np.isfinite(states[:, 1])
    pts += [states[good, :2] + r, states[good, :2] - r]
    pts = np.vstack(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * max(float(np.max(hi - lo)), 0.5)
    lo, hi = lo - pad, hi + pad
    width = FIGSIZE[0]
    left, right, bottom, top = MARGINS
    axes_width = width - left - right
    height = axes_width * (hi[1] - lo[1]) / (hi[0] - lo[0]) + bottom + top
    height = min(max(height, 0.5 * width), FIGSIZE[1])
    height = 2 * round(height * dpi / 2) / dpi          # whole, even pixels
    fig = Figure(figsize=(width, height), dpi=dpi)
    ax = fig.add_axes((left / width, bottom / height, axes_width / width, (height - bottom - top) / height))

    # the whole paths, faintly
    starts = [float(t_from) for t_from, _ in M.flights] + [float(times[-1])]
    for i, (_, flight) in enumerate(M.flights):
        a, b = max(starts[i], float(times[0])), min(starts[i + 1], float(times[-1]))
        if b <= a:
            continue
        ts = np.linspace(a, b, 200)
        x, y = flight.at(ts)[:2]
        ax.plot(x, y, color=C_IN if i == 0 else C_OUT, lw=1.0, alpha=0.3, gid="incoming" if i == 0 else "outgoing")
    q0 = P.task.initial_pose
    draw_arm(ax, P.arm, q0[0], q0[1], faint=True, label="initial pose", gid="initial_pose", zorder=1)
    ax.plot([0.0], [0.0], marker="^", ms=10, color="0.3", ls="none", zorder=2, gid="J1")
    ax.plot([dx], [dy], "x", color=C_TARGET, ms=10, mew=2.2, ls="none", label="target d", zorder=7, gid="target")

    A = {}
    (A["incoming_trail"],) = ax.plot([], [], color=C_IN, lw=1.6, label="incoming", gid="incoming_trail")
    (A["outgoing_trail"],) = ax.plot([], [], color=C_OUT, lw=1.6, label="outgoing", gid="outgoing_trail")
    (A["arm"],) = ax.plot([], [], "-", color=C_LINK, lw=4.0, solid_capstyle="round", marker="o", ms=6,
                          markevery=[0, 1], zorder=3, label="arm", gid="arm")
    (A["arm_bat"],) = ax.plot([], [], "-", color=C_BAT, lw=6.8, solid_capstyle="butt", zorder=3.1, label="bat",
                              gid="arm_bat")
    ox, oy = outline_at(P, *states[0, :2], states[0, 4])
    (A["object_fill"],) = ax.fill(ox, oy, color=C_OBJECT, alpha=0.2, zorder=4)
    A["object_fill"].set_gid("object_fill")
    (A["object"],) = ax.plot(ox, oy, color=C_OBJECT, lw=1.4, zorder=4.1, label="object", gid="object")
    (A["object_centre"],) = ax.plot([], [], "+", color=C_OBJECT, ms=7, zorder=4.2, gid="object_centre")
    A["clock"] = ax.text(0.98, 0.98, "", transform=ax.transAxes, ha="right", va="top", fontsize=8, gid="clock")

    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, framealpha=0.85, borderaxespad=0.0)
    title = "\n".join(textwrap.wrap(M.title, 80) + ([P.name] if getattr(P, "name", "") else []))
    ax.set_title(title, fontsize=8)
    _cache_background(fig, ax, list(A.values()))
    anim = BattingAnimation(fig, P, M, A, times, states, qs)
    anim.draw(0)
    return anim


def _cache_background(fig, ax, moving) -> None:
    """Render everything but the ``moving`` artists once, and put that picture behind them as a
    figure image in place of the static artists: a frame then draws an image and a few lines
    instead of the axes' ticks, labels and legend (several times faster). The figure must then
    be saved at its own dpi (:meth:`BattingAnimation.save` sees to it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    for a in moving:
        a.set_visible(False)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    background = np.asarray(canvas.buffer_rgba()).copy()
    for a in ax.get_children():
        if not any(a is m for m in moving):
            a.set_visible(False)
    fig.patch.set_visible(False)
    fig.add_artist(_Picture(background))
    for a in moving:
        a.set_visible(True)
    FigureCanvasBase(fig)   # no drawing canvas: a frame is drawn only when it is saved


class _Picture(Artist):
    """A figure-sized RGBA picture (rows from the top) drawn pixel for pixel at the figure's
    lower left corner, behind everything."""

    zorder = -10

    def __init__(self, rgba):
        super().__init__()
        self._rgba = np.ascontiguousarray(rgba[::-1])   # Agg's images have their rows from the bottom

    def draw(self, renderer):
        """Blit the picture (no resampling)."""
        if not self.get_visible():
            return
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, self._rgba)
        gc.restore()


def animate_plan(problem, plan: Plan, cmd=None, *, dpi: float | None = None) -> BattingAnimation:
    """:func:`animate` of :func:`plan_motion`."""
    return animate(problem, plan_motion(problem, plan, cmd), dpi=dpi)


def animate_throw(problem, outcome, throw, contact: str = "sweep", mode: str = "", *,
                  dpi: float | None = None) -> BattingAnimation:
    """:func:`animate` of :func:`throw_motion`."""
    return animate(problem, throw_motion(problem, outcome, throw, contact, mode), dpi=dpi)
