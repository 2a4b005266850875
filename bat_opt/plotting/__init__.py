"""Figures of the paper, drawn with matplotlib's object-oriented API.

* :func:`plot_batting` -- the batting configuration of Fig. 6(b) (the ellipse) and Fig. 7 (the
  polygon): the arm and bat at the hit, the object at impact, its incoming (blue) and outgoing
  (green) trajectories and the target d.
* :func:`plot_poses` -- Fig. 5(a): the feasible arm poses (theta1, theta2) over a range of hit
  times, for both Theta_2 branches, with the object outlines and their contact points (the
  curve segments of Sec. III-B/C) drawn beside.
* :func:`plot_region` -- Fig. 6(a): the region of feasible states (theta1, theta1_dot) at one hit
  time, bounded by the constraint curves of (26), (31) and Omega (Sec. III-D), with the curve
  eta_c of unconstrained minimum energy (Sec. III-E) and the plans' states.

Every function builds a :class:`matplotlib.figure.Figure` directly, so no GUI backend (and no
``pyplot`` state) is involved; it returns the figure and never shows it. Save it with
``fig.savefig(path)``.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
from contourpy import contour_generator
from matplotlib.colors import Normalize
from matplotlib.cm import ScalarMappable
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from bat_opt.model.backend import rotate
from bat_opt.model.arm import bat_point, link_dirs
from bat_opt.plan import Plan

__all__ = ["plot_batting", "plot_poses", "plot_region", "plot_commands", "plot_simulation"]

# colours: the paper's blue incoming and green outgoing trajectories (Fig. 6b)
C_IN = "tab:blue"
C_OUT = "tab:green"
C_LINK = "0.25"
C_BAT = "tab:orange"
C_TARGET = "tab:red"
C_OBJECT = "tab:purple"
CMAP = "viridis"
C_CONTACT = "crimson"
BRANCH_MARKERS = (("standard", "o"), ("mirrored", "^"))


def _fmt(v, spec=".3f", unit=""):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return f"{v:{spec}}{unit}" if math.isfinite(v) else "n/a"


def _finite(*vals) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in vals)
    except (TypeError, ValueError):
        return False


def _arm_points(arm, theta1, theta2):
    """J1, J2, the bat's near end (a = l2) and its far end (a = l2 + lb), as (x, y) pairs."""
    (c1, s1), _ = link_dirs(theta1, theta2)
    j2 = (arm.l1 * c1, arm.l1 * s1)
    near = bat_point(arm, theta1, theta2, arm.l2)
    far = bat_point(arm, theta1, theta2, arm.l2 + arm.lb)
    return (0.0, 0.0), tuple(map(float, j2)), tuple(map(float, near)), tuple(map(float, far))


def _draw_arm(ax, arm, theta1, theta2, *, faint=False, label=None, gid="arm", color=None, zorder=3):
    """Draw link 1, link 2 and the bat; returns (arm line, bat line)."""
    j1, j2, near, far = _arm_points(arm, theta1, theta2)
    alpha = 0.3 if faint else 1.0
    lw = 2.0 if faint else 4.0
    ls = "--" if faint else "-"
    link_c = color or ("0.5" if faint else C_LINK)
    bat_c = color or ("0.5" if faint else C_BAT)
    (arm_line,) = ax.plot([j1[0], j2[0], near[0]], [j1[1], j2[1], near[1]], ls, color=link_c, lw=lw,
                          alpha=alpha, solid_capstyle="round", marker="o", ms=4 if faint else 6,
                          markevery=[0, 1], label=label, zorder=zorder)
    arm_line.set_gid(gid)
    (bat_line,) = ax.plot([near[0], far[0]], [near[1], far[1]], ls, color=bat_c, lw=1.7 * lw, alpha=alpha,
                          solid_capstyle="butt", label=None if faint else "bat", zorder=zorder + 0.1)
    bat_line.set_gid(gid + "_bat")
    return arm_line, bat_line


def _sampling_noun(problem) -> str:
    """What the problem's contact sampling count counts."""
    return {"vertex_normals": "normals per vertex"}.get(problem.object.shape.sampling, "contact samples per time")


def _outline_at(problem, x, y, angle):
    """The object's boundary in the world frame, centred at (x, y) and rotated by angle."""
    xy = np.asarray(problem.object.shape.outline(), dtype=float)
    ox, oy = rotate(float(angle), xy[:, 0], xy[:, 1])
    return x + ox, y + oy


def _incoming_end(problem, plan) -> float:
    """Time up to which the incoming flight is drawn."""
    if _finite(plan.t_hit) and plan.t_hit > 0:
        return float(plan.t_hit)
    P = problem
    if P.task.hit_time is not None:      # a failed plan for a prescribed hit time
        return float(P.task.hit_time)
    window = P.reach_window()
    if window is not None:
        return float(window[1])
    # never in reach: draw until the centre falls below the target (or J1), at most 2 s
    floor = min(0.0, P.task.target[1]) - 0.5
    ts = np.linspace(0.0, 2.0, 2001)
    _, y, _, vy = (np.asarray(v) for v in P.flight.at(ts)[:4])
    below = np.flatnonzero((y < floor) & (vy < 0))
    t = ts[below[0]] if below.size else 2.0
    return float(min(max(t, 0.1), 2.0))


def plot_batting(problem, plan: Plan) -> Figure:
    """The batting configuration of Figs. 6(b) and 7.

    Draws the arm at the hit (link 1 from J1 to J2, link 2 to distance l2, the bat from l2 to
    l2 + lb in orange), the initial pose faintly, the object outline at impact, the incoming
    trajectory of its centre from t = 0 to the hit (blue), the outgoing one from the hit to the
    closest approach of the target (green), the target d (red cross) and the contact point with
    its normal n (inward to the object: the bat pushes along +n). For a plan that is not ok,
    only the incoming trajectory (to the plan's or the task's hit time, else until the object
    leaves the bat's reach),
    the initial pose and the target are drawn -- plus the rejected arm pose if the plan has one
    -- and the plan's reason becomes the title.
    """
    P = problem
    arm = P.arm
    fig = Figure(figsize=(7.5, 6.0), layout="constrained")
    ax = fig.add_subplot()
    ok = bool(plan.ok)

    # J1's base and the arm's initial pose
    ax.plot([0.0], [0.0], marker="^", ms=12, color="0.3", ls="none", zorder=2, gid="J1")
    q0 = P.task.initial_pose
    _draw_arm(ax, arm, q0[0], q0[1], faint=True, label="initial pose", gid="initial_pose", zorder=1)

    # incoming flight, t = 0 .. t_hit
    t_end = _incoming_end(P, plan)
    t_in = np.linspace(0.0, t_end, 200)
    x_in, y_in = P.flight.at(t_in)[:2]
    (l_in,) = ax.plot(x_in, y_in, color=C_IN, lw=1.8, label="incoming")
    l_in.set_gid("incoming")
    x0, y0, _, _, ang0, _ = (float(v) for v in P.flight.at(0.0))
    ax.plot([x0], [y0], "o", color=C_IN, ms=4, zorder=4)
    ox, oy = _outline_at(P, x0, y0, ang0)
    ax.plot(ox, oy, color=C_OBJECT, lw=0.8, alpha=0.35, zorder=2, gid="object_start")

    have_pose = _finite(*plan.theta, plan.t_hit)
    if have_pose:
        th1, th2 = (float(v) for v in plan.theta)
        xh, yh, _, _, angh, _ = (float(v) for v in P.flight.at(plan.t_hit))
        # the object at impact
        ox, oy = _outline_at(P, xh, yh, angh)
        ax.fill(ox, oy, color=C_OBJECT, alpha=0.15 if ok else 0.08, zorder=2)
        (l_obj,) = ax.plot(ox, oy, color=C_OBJECT, lw=1.5, alpha=1.0 if ok else 0.5, label="object at impact",
                           zorder=2.5)
        l_obj.set_gid("object")
        ax.plot([xh], [yh], "+", color=C_OBJECT, ms=8, zorder=4, gid="object_centre")
        # the arm at the hit (for a rejected plan: dashed red)
        if ok:
            _draw_arm(ax, arm, th1, th2, label="arm at impact", gid="arm", zorder=3)
        else:
            _draw_arm(ax, arm, th1, th2, faint=True, label="rejected pose", gid="arm", color=C_TARGET,
                      zorder=3)

        if ok and _finite(*plan.contact_point, *plan.contact_normal):
            px, py = (float(v) for v in plan.contact_point)
            nx, ny = (float(v) for v in plan.contact_normal)
            ax.plot([px], [py], "o", color="k", ms=5, zorder=6, label="contact p", gid="contact")
            L = 0.6 * arm.lb
            ax.annotate("", xy=(px + L * nx, py + L * ny), xytext=(px, py), zorder=6, gid="normal",
                        arrowprops=dict(arrowstyle="-|>", color="k", lw=1.3, shrinkA=0, shrinkB=0))
            ax.annotate("n", xy=(px + L * nx, py + L * ny), xytext=(4, 4), textcoords="offset points",
                        fontsize=10, zorder=6)

        # outgoing flight, hit .. closest approach of the target
        V = plan.object_velocity_after
        if ok and _finite(*V, plan.flight_time):
            g = P.model.gravity
            t_out = np.linspace(0.0, float(plan.flight_time), 200)
            x_out = xh + float(V[0]) * t_out
            y_out = yh + float(V[1]) * t_out - 0.5 * g * t_out**2
            (l_out,) = ax.plot(x_out, y_out, color=C_OUT, lw=1.8, label="outgoing")
            l_out.set_gid("outgoing")
            w = float(plan.object_angular_velocity_after)
            if math.isfinite(w):
                ang_end = angh + w * float(plan.flight_time)
                ox, oy = _outline_at(P, x_out[-1], y_out[-1], ang_end)
                ax.plot(ox, oy, color=C_OUT, lw=0.8, alpha=0.5, zorder=2, gid="object_end")

    # the target d
    dx, dy = (float(v) for v in P.task.target)
    (l_d,) = ax.plot([dx], [dy], "x", color=C_TARGET, ms=12, mew=2.5, ls="none", label="target d", zorder=7)
    l_d.set_gid("target")

    if ok:
        title = (f"{plan.planner}: hit at t = {_fmt(plan.t_hit)} s, E = {_fmt(plan.energy)} J, "
                 f"target error = {_fmt(plan.target_error * 1e3 if _finite(plan.target_error) else math.nan, '.3g')} mm")
        sub = (f"theta = ({_fmt(plan.theta[0])}, {_fmt(plan.theta[1])}) rad, "
               f"theta_dot = ({_fmt(plan.theta_dot[0])}, {_fmt(plan.theta_dot[1])}) rad/s")
        title = title + "\n" + sub
    else:
        status = getattr(plan.status, "value", str(plan.status))
        reason = plan.reason or "no reason given"
        title = f"{plan.planner}: no feasible hit ({status})\n" + "\n".join(textwrap.wrap(reason, 90))
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    if P.name:
        fig.suptitle(P.name, fontsize=10)
    return fig


def _pick(n_avail: int, k: int):
    """k indices spread evenly over range(n_avail)."""
    if k <= 0 or n_avail <= 0:
        return np.empty(0, dtype=int)
    if k >= n_avail:
        return np.arange(n_avail)
    return np.unique(np.round(np.linspace(0, n_avail - 1, k)).astype(int))


def plot_poses(problem, times, samples: int | None = None, *, outlines: int = 4) -> Figure:
    """Fig. 5(a): the feasible arm poses over a range of hit times.

    Every pose (theta1, theta2) that puts the bat on a contact satisfying (16)-(19), n_x > 0, the
    task conditions (13), (14) and the joint ranges Theta_1 and Theta_2 -- in the "standard" branch
    (circles) and the "mirrored" one (triangles) -- is plotted, coloured by its hit time; the
    joint ranges and the arm's initial pose are marked. The joint velocities are not considered
    (that is Fig. 6a's question).

    ``samples`` overrides the problem's number of contact samples per hit time (smooth shapes;
    a polygon's contacts are its vertices with ``planner.vertex_normals`` normals each). With
    ``outlines`` > 0 a second axes shows the object at that many of the times (spread over those
    with feasible poses) in the world frame, with the contact points of their feasible poses,
    the object's flight and the bat's reach around J1; ``outlines=0`` draws the poses alone.
    Both axes share the colour bar of hit time.
    """
    from bat_opt.planners.discretised import evaluate

    P = problem if samples is None else problem.with_settings(samples=int(samples))
    arm = P.arm
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.size == 0:
        raise ValueError("plot_poses: times must not be empty")
    st = evaluate(P, times, branches=("standard", "mirrored"), velocities=False)

    # one point per pose and time: the two roots of (12) give every pose twice
    key = np.stack([st.ti, st.branch, np.round(st.theta1, 9), np.round(st.theta2, 9)], axis=-1) \
        if len(st.ti) else np.empty((0, 4))
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    ti, br = st.ti[first].astype(int), st.branch[first].astype(int)
    th1, th2 = st.theta1[first], st.theta2[first]
    px, py = st.px[first], st.py[first]
    tt = times[ti]

    lo, hi = float(times.min()), float(times.max())
    if hi <= lo:
        lo, hi = lo - 0.005, hi + 0.005
    norm = Normalize(lo, hi)
    sm = ScalarMappable(norm=norm, cmap=CMAP)

    two = outlines > 0
    fig = Figure(figsize=(13.0, 5.8) if two else (7.5, 5.8), layout="constrained")
    if two:
        ax, ax2 = fig.subplots(1, 2, gridspec_kw=dict(width_ratios=[1.0, 1.0]))
    else:
        ax, ax2 = fig.add_subplot(), None

    # --- (theta1, theta2) --------------------------------------------------------------------
    (a1, b1) = arm.theta1_range
    ax.axvline(a1, color="0.6", ls="--", lw=0.8)
    ax.axvline(b1, color="0.6", ls="--", lw=0.8)
    for b, ls in (("standard", "--"), ("mirrored", ":")):
        a2, b2 = arm.theta2_limits(b)
        ax.hlines([a2, b2], a1, b1, colors="0.6", linestyles=ls, lw=0.8)
    handles = []
    for bi, (b, marker) in enumerate(BRANCH_MARKERS):
        m = br == bi
        sc = ax.scatter(th1[m], th2[m], c=tt[m], cmap=CMAP, norm=norm, s=7, marker=marker, linewidths=0,
                        zorder=3)
        sc.set_gid(f"poses_{b}")
        lo2, hi2 = arm.theta2_limits(b)
        handles.append(Line2D([], [], marker=marker, color="0.35", ls="none", ms=5,
                              label=f"{b} $\\Theta_2$ = [{lo2:g}, {hi2:g}]: {int(m.sum())} poses"))
    q0 = P.task.initial_pose
    (star,) = ax.plot([q0[0]], [q0[1]], "*", color=C_TARGET, ms=11, ls="none", label="initial pose", zorder=4,
                      gid="initial_pose")
    handles.append(star)
    handles.append(Line2D([], [], color="0.6", ls="--", lw=0.8, label="$\\Theta_1$, standard $\\Theta_2$ limits"))
    handles.append(Line2D([], [], color="0.6", ls=":", lw=0.8, label="mirrored $\\Theta_2$ limits"))
    ax.set_xlabel(r"$\theta_1$ [rad]")
    ax.set_ylabel(r"$\theta_2$ [rad]")
    when = (f"t = {times[0]:.3f} s" if len(times) == 1 else
            f"{len(times)} hit times, t = {times.min():.3f} .. {times.max():.3f} s")
    ax.set_title(f"feasible arm poses at {when} ({P.contact_samples} {_sampling_noun(P)})", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(handles=handles, loc="center right", fontsize=8, framealpha=0.85)
    if len(th1) == 0:
        ax.text(0.5, 0.5, "no feasible poses at these times", transform=ax.transAxes, ha="center",
                va="center", color=C_TARGET)

    # --- the object and its contact points ---------------------------------------------------
    if two:
        with_poses = np.flatnonzero(np.bincount(ti, minlength=len(times)) > 0)
        pool = with_poses if len(with_poses) else np.arange(len(times))
        chosen = pool[_pick(len(pool), int(outlines))]
        # the flight from t = 0 over the whole range, the target and J1 set the view
        tf = np.linspace(0.0, max(times.max(), 0.0), 200)
        fx, fy = P.flight.at(tf)[:2]
        dx, dy = (float(v) for v in P.task.target)
        r_obj = P.object.shape.bounding_radius
        pad = 2.0 * r_obj
        ax2.set_xlim(min(fx.min(), dx, 0.0) - pad, max(fx.max(), dx, 0.0) + pad)
        ax2.set_ylim(min(fy.min(), dy, 0.0) - pad, max(fy.max(), dy, 0.0) + pad)
        ax2.set_autoscale_on(False)
        ax2.plot(fx, fy, color="0.6", lw=1.0, label="centre's flight", zorder=1)
        phi = np.linspace(0, 2 * np.pi, 400)
        for r, lab in ((arm.l1 + arm.l2, None), (arm.reach, "bat's reach (l1 + l2 .. l1 + l2 + lb)")):
            ax2.plot(r * np.cos(phi), r * np.sin(phi), color="0.75", lw=0.8, ls="--", label=lab, zorder=0)
        ax2.plot([0.0], [0.0], marker="^", ms=10, color="0.3", ls="none", zorder=2)
        cmap = sm.get_cmap()
        for k in chosen:
            t = times[k]
            col = cmap(norm(t))
            x, y, _, _, ang, _ = (float(v) for v in P.flight.at(t))
            m = np.flatnonzero(ti == k)
            if len(m):
                # one batting configuration per time, as Fig. 5 superimposes them: the median pose
                j = m[np.argsort(th1[m])[len(m) // 2]]
                _draw_arm(ax2, arm, th1[j], th2[j], faint=True, color=col, gid=f"arm_{k}", zorder=1.5)
            ox, oy = _outline_at(P, x, y, ang)
            (ln,) = ax2.plot(ox, oy, color=col, lw=1.6, zorder=3)
            ln.set_gid(f"outline_{k}")
            ax2.plot([x], [y], "+", color=col, ms=6, zorder=3)
            ax2.annotate(f"t = {t:.3f} s", (x, y), xytext=(8, 8), textcoords="offset points",
                         fontsize=7, color="0.2")
            sc = ax2.scatter(px[m], py[m], color=C_CONTACT, s=9, linewidths=0, zorder=4)
            sc.set_gid(f"contacts_{k}")
        ax2.plot([], [], "o", color=C_CONTACT, ms=3, ls="none", label="contacts of feasible poses")
        ax2.plot([], [], "--", color="0.5", lw=2, alpha=0.5, label=r"a feasible pose (median $\theta_1$)")
        ax2.plot([dx], [dy], "x", color=C_TARGET, ms=10, mew=2, ls="none", label="target d", zorder=5,
                 gid="target")
        ax2.set_aspect("equal", adjustable="box")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.set_title(f"the object at {len(chosen)} of the times, with the contact points of its feasible poses",
                      fontsize=9)
        ax2.grid(True, alpha=0.3)
        ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=7, frameon=False)
        fig.colorbar(sm, ax=[ax, ax2], label="hit time t [s]", shrink=0.9, pad=0.01)
    else:
        fig.colorbar(sm, ax=ax, label="hit time t [s]")
    if P.name:
        fig.suptitle(P.name, fontsize=10)
    return fig


# --- Fig. 6(a): the region of feasible states ------------------------------------------------

#: the two terms of the max on the left of (31) and the three of the min on its right,
#: r_k = Delta theta_k / theta_k_dot
_LHS_TERMS = (r"$|\dot\theta_1|/\delta_1$", r"$|\dot\theta_2|/\delta_2 - 2(r_1 - r_2)$")
_RHS_TERMS = (r"$2r_1$", r"$4r_2 - 2r_1$", r"$2(\tau_{max} - \tau_p - r_1)$")
#: a colour per (lhs term, rhs term) pair of (31)
_PAIR_COLOURS = {(0, 0): "tab:blue", (0, 1): "tab:brown", (0, 2): "tab:orange",
                 (1, 0): "0.35", (1, 1): "tab:purple", (1, 2): "tab:pink"}
C_REGION = "#7fd17f"
C_OMEGA2 = "tab:red"
C_THETA2_ZERO = "tab:cyan"
#: (marker, colour, size) of the plans, in the order given
PLAN_MARKERS = (("o", "tab:green", 13), ("s", "tab:red", 8), ("D", "tab:blue", 6), ("^", "tab:purple", 9),
                ("v", "tab:brown", 9), ("P", "tab:olive", 9))
#: a run of fewer poses is drawn on this many theta1 columns, the pose data interpolated between
_REGION_COLUMNS = 300
#: how far below zero the margin of (31) may be at a vertex of an equality curve of (31) for
#: that vertex to count as the region's boundary [fraction of the swing budget]: the vertices
#: come from a linear interpolation of the grid, so they sit a little off the exact curve
_REGION_EDGE_TOL = 1e-3


def _region_terms(problem, dtheta1, dtheta2, lam1, lam2, theta1_dot, budget):
    """Every constraint on theta1_dot at a pose (Sec. III-D), broadcast over the arguments.

    Returns a dict: ``theta2_dot`` from (25); ``lhs``, ``rhs`` of (31) from the planner's own
    bat_opt.swing.timing_bounds; the terms ``L`` (2, ...) and ``R`` (3, ...) of its max and min;
    ``ok`` -- (26), (31), Omega_1 and Omega_2 hold, as the planner tests them -- and ``margin``,
    dimensionless, continuous away from the poles of r_k and >= 0 exactly where ``ok`` is (for
    the filled contour).
    """
    from bat_opt.model.swing import timing_bounds, timing_terms

    arm = problem.arm
    (d1, d2), (w1, w2) = arm.phi, arm.omega
    theta2_dot = lam1 + lam2 * theta1_dot
    with np.errstate(divide="ignore", invalid="ignore"):
        args = (dtheta1, dtheta2, theta1_dot, theta2_dot, d1, d2, budget, problem.swing_eps)
        lhs, rhs = timing_bounds(*args)
        L, R = (np.stack(np.broadcast_arrays(*terms)) for terms in timing_terms(*args))
        ok = ((theta1_dot * dtheta1 > 0) & (theta2_dot * dtheta2 > 0) & (lhs <= rhs)
              & (np.abs(theta1_dot) <= w1) & (np.abs(theta2_dot) <= w2))
        scale = max(float(np.max(budget)), 1e-3)
        margin = np.minimum.reduce(np.broadcast_arrays(
            (rhs - lhs) / scale, theta1_dot * np.sign(dtheta1) / w1, theta2_dot * np.sign(dtheta2) / w2,
            (w2 - np.abs(theta2_dot)) / w2, (w1 - np.abs(theta1_dot)) / w1))
    margin = np.clip(np.where(np.isnan(margin), -1.0, margin), -1.0, 1.0)
    # (26) is strict: a grid point exactly on it is outside
    margin = np.where(ok, np.maximum(margin, 0.0), np.minimum(margin, -1e-12))
    return dict(theta2_dot=theta2_dot, lhs=lhs, rhs=rhs, L=L, R=R, ok=ok, margin=margin)


def _pose_runs(st) -> list:
    """The poses of States ``st`` as runs along which theta1 is a smooth function of the contact.

    A run is one (branch, configuration (20), root of (12)) group, cut where the contact
    parameter jumps (a removed stretch of the boundary, a polygon's next vertex) or theta1 turns
    back; each run is its pose indices in increasing theta1, without repeated theta1.
    """
    runs = []
    keys = np.stack([st.branch, st.config, st.root], axis=-1)
    for key in np.unique(keys, axis=0):
        idx = np.flatnonzero(np.all(keys == key, axis=-1))
        idx = idx[np.argsort(st.s[idx], kind="stable")]
        pieces = [idx]
        if len(idx) > 2:
            ds, dth = np.diff(st.s[idx]), np.diff(st.theta1[idx])
            turn = np.concatenate([[False], np.sign(dth[1:]) != np.sign(dth[:-1])])
            pieces = np.split(idx, np.flatnonzero((ds > 1.5 * np.median(ds)) | turn) + 1)
        for piece in pieces:
            piece = piece[np.argsort(st.theta1[piece], kind="stable")]
            _, first = np.unique(st.theta1[piece], return_index=True)
            runs.append((tuple(int(k) for k in key), piece[np.sort(first)]))
    return runs


def _run_data(st, run, at=None):
    """(theta1, theta2, lam1, lam2) of the poses ``run``, or interpolated in theta1 at ``at``."""
    th1 = np.asarray(st.theta1[run], dtype=float)
    data = [np.asarray(v[run], dtype=float) for v in (st.theta2, st.lam1, st.lam2)]
    if at is None:
        return (th1, *data)
    at = np.asarray(at, dtype=float)
    return (at, *(np.interp(at, th1, v) for v in data))


def _region_grid(problem, st, run, hit_time, theta1_dot_points):
    """The constraints of the poses ``run`` on a grid of theta1_dot over [-Omega_1, Omega_1].

    Columns are the poses' theta1 and, for a run of fewer than _REGION_COLUMNS poses, theta1
    values in between with the pose data (theta2, lam1, lam2) interpolated linearly in theta1
    (the poses sample a smooth curve). Returns the _region_terms dict, arrays of shape
    (theta1_dot_points, columns), with ``theta1`` (columns), ``theta1_dot`` (rows) and
    ``is_pose`` (columns that are sampled poses).
    """
    P, arm = problem, problem.arm
    q0 = P.task.initial_pose
    th1 = np.asarray(st.theta1[run], dtype=float)
    cols = th1
    if 2 <= len(th1) < _REGION_COLUMNS:
        cols = np.union1d(th1, np.linspace(th1[0], th1[-1], _REGION_COLUMNS))
    x, th2, lam1, lam2 = _run_data(st, run, cols)
    w1 = arm.omega[0]
    y = np.linspace(-w1, w1, int(theta1_dot_points))
    terms = _region_terms(P, (x - q0[0])[None, :], (th2 - q0[1])[None, :], lam1[None, :], lam2[None, :],
                          y[:, None], P.swing_budget(hit_time))
    terms.update(theta1=x, theta1_dot=y, theta2=th2, lam1=lam1, lam2=lam2, is_pose=np.isin(x, th1))
    return terms


def _pieces(mask):
    """Index ranges [a, b) of the runs of True in a 1-D mask."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2], edges[1::2]))


def _equality_curves(problem, st, run, g, budget):
    """The curves L_i = R_j of (31) at the poses ``run``, split where they bound the region.

    Returns {(i, j): [(vertices (N, 2), [(a, b), ...] the stretches bounding the region)]}. The
    curves are taken where (26) holds (the other side holds the poles of r_k); a vertex bounds
    the region if, with the pose data interpolated to its theta1, L_i and R_j are the active
    terms of (31), (31) holds there up to _REGION_EDGE_TOL and so do (26), Omega_1 and Omega_2.
    """
    q0 = problem.task.initial_pose
    x, y = g["theta1"], g["theta1_dot"]
    side26 = (y[:, None] * (x - q0[0])[None, :] > 0) & (g["theta2_dot"] * (g["theta2"] - q0[1])[None, :] > 0)
    tol = _REGION_EDGE_TOL * max(budget, 1e-3)
    curves: dict = {}
    for i in range(2):
        for j in range(3):
            F = g["L"][i] - g["R"][j]
            F = np.ma.masked_array(F, mask=~side26 | ~np.isfinite(F))
            if F.mask.all():
                continue
            for line in contour_generator(x, y, F).lines(0.0):
                line = np.asarray(line, dtype=float)
                if len(line) < 2:
                    continue
                vx, th2, lam1, lam2 = _run_data(st, run, line[:, 0])
                t = _region_terms(problem, vx - q0[0], th2 - q0[1], lam1, lam2, line[:, 1], budget)
                with np.errstate(invalid="ignore"):
                    edge = ((t["rhs"] - t["lhs"] >= -tol) & (t["margin"] > -_REGION_EDGE_TOL)
                            & (np.argmax(t["L"], axis=0) == i) & (np.argmin(t["R"], axis=0) == j))
                curves.setdefault((i, j), []).append((line, [(a, b) for a, b in _pieces(edge) if b - a >= 2]))
    return curves


def _in_view(ax, x, y) -> bool:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    x, y = np.asarray(x, float), np.asarray(y, float)
    return bool(np.any((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)))


def plot_region(problem, hit_time: float, plans=(), samples: int | None = None,
                theta1_dot_points: int = 400) -> Figure:
    """Fig. 6(a): the region of feasible states (theta1, theta1_dot) at the hit time ``hit_time``.

    The feasible poses (theta1, theta2(theta1)) at that time come from the discretised pipeline
    (bat_opt.discretised.evaluate), grouped by branch, arm configuration (20) and root of (12)
    into runs along which theta1 varies smoothly. For each pose, theta1_dot is gridded over
    Omega_1 with ``theta1_dot_points`` values and every grid point is tested as the planner
    tests it: (26), (31) (bat_opt.swing.timing_bounds, with Delta theta_k from the start pose and
    tau_max - tau_p = hit_time - planning_latency) and |theta2_dot| <= Omega_2, with
    theta2_dot = lam1 + lam2 theta1_dot (25). The feasible set is filled green; between sampled
    poses (marked by ticks along the bottom, dark where a theta1_dot is feasible) the pose data
    are interpolated linearly in theta1. Every pair of terms of (31) whose equality curve bounds
    the region is drawn solid and coloured where it does and dashed gray where it runs on,
    labelled by its inequality (which holds on the region's side). |theta2_dot| = Omega_2 and
    theta2_dot = 0 (26) are dashed; eta_c(theta1), the unconstrained minimiser of E along (25),
    is black and xi(theta1), the planner's minimum-energy theta1_dot of each pose, dotted. Each
    plan of ``plans`` (bat_opt.plan.Plan) is marked at (theta1, theta1_dot), its energy in the
    legend; a plan for another hit time is drawn hollow.

    ``samples`` overrides the problem's number of contact samples. A hit time without feasible
    poses or without feasible states gives a figure that says why.
    """
    from bat_opt.planners.discretised import evaluate
    from bat_opt.planners.discretised import plan as discretised_plan

    P = problem if samples is None else problem.with_settings(samples=int(samples))
    arm = P.arm
    w1, w2 = arm.omega
    hit_time = float(hit_time)
    budget = P.swing_budget(hit_time)
    st = evaluate(P, [hit_time])
    feasible = st.feasible
    have_states = bool(np.any(feasible))
    runs = _pose_runs(st) if len(st.theta1) else []

    fig = Figure(figsize=(10.0, 6.2), layout="constrained")
    ax = fig.add_subplot()
    handles = []
    curves: dict = {}
    guides = []     # (gid, x, y) of the curves that may lie outside the view
    for ri, (_, run) in enumerate(runs):
        g = _region_grid(P, st, run, hit_time, theta1_dot_points)
        x, y = g["theta1"], g["theta1_dot"]
        if len(x) >= 2 and np.any(g["ok"]):
            cs = ax.contourf(x, y, g["margin"], levels=[0.0, 2.0], colors=[C_REGION], zorder=1)
            cs.set_gid(f"region_{ri}")
            for (i, j), lines in _equality_curves(P, st, run, g, budget).items():
                curves.setdefault((i, j), []).extend(lines)
        elif len(x) == 1:   # a lone pose: its feasible intervals of theta1_dot
            for a, b in _pieces(g["ok"][:, 0]):
                ax.vlines(x[0], y[a], y[b - 1], colors=C_REGION, lw=4, zorder=1, gid=f"region_{ri}")
        # |theta2_dot| = Omega_2 and theta2_dot = 0: theta1_dot = (c - lam1) / lam2
        with np.errstate(divide="ignore", invalid="ignore"):
            for c, gid, col, ls in ((w2, "omega2", C_OMEGA2, "--"), (-w2, "omega2", C_OMEGA2, "--"),
                                    (0.0, "theta2_dot_zero", C_THETA2_ZERO, "-.")):
                yc = (c - g["lam1"]) / g["lam2"]
                ax.plot(x, yc, ls, color=col, lw=1.2, zorder=2, gid=gid)
                guides.append((gid, x, yc))
        ax.plot(st.theta1[run], st.eta_c[run], "-", color="k", lw=1.6, zorder=4, gid="eta_c")
        guides.append(("eta_c", st.theta1[run], st.eta_c[run]))
        if np.any(feasible[run]):
            ax.plot(st.theta1[run], st.theta1_dot[run], ":", color="k", lw=1.5, zorder=4, gid="xi")

    if have_states:
        handles.append(Patch(color=C_REGION, label="feasible states"))
    # the (31) curves that bound the region somewhere: in full dashed gray, solid where they do
    bounding = sorted(k for k, lines in curves.items() if any(segs for _, segs in lines))
    for i, j in bounding:
        colour = _PAIR_COLOURS[(i, j)]
        for line, segs in curves[(i, j)]:
            ax.plot(line[:, 0], line[:, 1], "--", color="0.55", lw=0.9, zorder=2, gid=f"constraint_{i}{j}_ext")
            for a, b in segs:
                ax.plot(line[a:b, 0], line[a:b, 1], "-", color=colour, lw=2.6, zorder=3, solid_capstyle="butt",
                        gid=f"constraint_{i}{j}")
        handles.append(Line2D([], [], color=colour, lw=2.6, label=f"(31): {_LHS_TERMS[i]} $\\leq$ {_RHS_TERMS[j]}"))
    if bounding:
        handles.append(Line2D([], [], color="0.55", ls="--", lw=0.9, label="(31) curves beyond the region"))

    # the plans
    for k, p in enumerate(plans):
        marker, colour, size = PLAN_MARKERS[k % len(PLAN_MARKERS)]
        name = p.planner or f"plan {k + 1}"
        if p.ok and _finite(p.theta[0], p.theta_dot[0]):
            other_time = not (_finite(p.t_hit) and abs(float(p.t_hit) - hit_time) <= 1e-9)
            label = f"{name}: E = {_fmt(p.energy)} J at ({_fmt(p.theta[0])}, {_fmt(p.theta_dot[0])})"
            if other_time:
                label += f", hit at t = {_fmt(p.t_hit)} s"
            (ln,) = ax.plot([float(p.theta[0])], [float(p.theta_dot[0])], marker, ms=size, ls="none",
                            mfc="none" if other_time else colour, mec=colour if other_time else "k",
                            mew=1.5 if other_time else 1.0, label=label, zorder=7 + 0.1 * k)
            ln.set_gid(f"plan_{k}")
            handles.append(ln)
        else:
            status = getattr(p.status, "value", str(p.status))
            handles.append(Line2D([], [], marker=marker, color=colour, ls="none", mfc="none",
                                  label=f"{name}: no plan ({status})"))

    # the view: the feasible theta1 (padded) if any, else every pose, and the plans' theta1;
    # Omega_1 in theta1_dot
    ax.axhline(0.0, color="0.7", lw=0.8, zorder=0)
    for sgn in (-1, 1):
        ax.axhline(sgn * w1, color="0.3", ls=":", lw=1.3, zorder=0, gid="omega1")
    if len(st.theta1):
        lo_all, hi_all = float(st.theta1.min()), float(st.theta1.max())
        if have_states:
            lo, hi = float(st.theta1[feasible].min()), float(st.theta1[feasible].max())
            pad = max(0.6 * (hi - lo), 0.03)
            x0, x1 = max(lo - pad, lo_all - 0.01), min(hi + pad, hi_all + 0.01)
        else:
            pad = max(0.05 * (hi_all - lo_all), 0.01)
            x0, x1 = lo_all - pad, hi_all + pad
        marked = [float(p.theta[0]) for p in plans if p.ok and _finite(p.theta[0])]
        if marked:
            pad = 0.05 * (max(x1, *marked) - min(x0, *marked))
            x0, x1 = min(x0, min(marked) - pad), max(x1, max(marked) + pad)
        ax.set_xlim(x0, x1)
        trans = ax.get_xaxis_transform()
        ax.plot(st.theta1[~feasible], np.full(int((~feasible).sum()), 0.012), "|", color="0.6", ms=8, alpha=0.6,
                transform=trans, zorder=5, gid="poses")
        ax.plot(st.theta1[feasible], np.full(int(feasible.sum()), 0.012), "|", color="0.1", ms=8,
                transform=trans, zorder=5, gid="poses_feasible")
    ax.set_ylim(-1.06 * w1, 1.06 * w1)

    if runs:
        outside = lambda gid: "" if any(_in_view(ax, gx, gy) for g_, gx, gy in guides if g_ == gid) \
            else " (beyond the view)"
        handles.append(Line2D([], [], color=C_OMEGA2, ls="--", lw=1.2,
                              label=r"$|\dot\theta_2| = \Omega_2$" + outside("omega2")))
        handles.append(Line2D([], [], color=C_THETA2_ZERO, ls="-.", lw=1.2,
                              label=r"$\dot\theta_2 = 0$ (26)" + outside("theta2_dot_zero")))
        handles.append(Line2D([], [], color="k", lw=1.6, label=r"$\eta_c(\theta_1)$: $\partial E/\partial\dot\theta_1 = 0$"
                              + outside("eta_c")))
        if have_states:
            handles.append(Line2D([], [], color="k", ls=":", lw=1.5,
                                  label=r"$\xi(\theta_1)$: the planner's min-E $\dot\theta_1$ per pose"))
        handles.append(Line2D([], [], color="0.1", marker="|", ls="none", ms=9,
                              label="sampled poses (gray: no feasible $\\dot\\theta_1$)"))
    handles.append(Line2D([], [], color="0.3", ls=":", lw=1.3, label=r"$\pm\Omega_1$"))

    if not have_states:
        if len(st.theta1):
            msg = (f"{len(st.theta1)} feasible poses at t = {hit_time:.3f} s, but no theta1_dot satisfies "
                   f"(26), (31) and Omega at any of them")
        else:
            fail = discretised_plan(P, hit_time=hit_time)
            msg = f"no feasible poses at t = {hit_time:.3f} s: " + (fail.reason or fail.status.value)
        ax.text(0.5, 0.5, "\n".join(textwrap.wrap(msg, 70)), transform=ax.transAxes, ha="center", va="center",
                color=C_TARGET, fontsize=9, gid="message",
                bbox=dict(boxstyle="round", fc="white", ec=C_TARGET, alpha=0.9))

    ax.set_xlabel(r"$\theta_1$ [rad]")
    ax.set_ylabel(r"$\dot\theta_1$ [rad/s]")
    ax.grid(True, alpha=0.3)
    if have_states:
        th = st.theta1[feasible]
        found = (f"feasible $\\theta_1$ in [{th.min():.3f}, {th.max():.3f}] rad "
                 f"({int(feasible.sum())} of {len(st.theta1)} sampled poses)")
    else:
        found = f"no feasible states ({len(st.theta1)} feasible poses)"
    n_c, noun = P.contact_samples, _sampling_noun(P)
    ax.set_title(f"feasible states $(\\theta_1, \\dot\\theta_1)$ at hit time t = {hit_time:.3f} s: {found}\n"
                 f"impact model {P.model.impact}, energy model {P.model.energy}, "
                 f"$\\tau_p$ = {P.task.planning_latency:g} s, {n_c} {noun}", fontsize=9)
    if P.name:
        fig.suptitle(P.name, fontsize=10)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9,
              title=r"$r_k = \Delta\theta_k / \dot\theta_k$", title_fontsize=8)
    return fig


def plot_commands(problem, plan: Plan, cmd) -> Figure:
    """The exported commands per joint against time: positions, velocities, accelerations and
    torques of WAM joints 2 and 4 (planar theta1, theta2), with the limits and the hit marked."""
    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(4, 2, sharex=True)
    arm = problem.arm
    rows = [("position [rad]", cmd.q, None), ("velocity [rad/s]", cmd.dq, arm.omega),
            ("acceleration [rad/s$^2$]", cmd.ddq, arm.phi), ("torque [N m]", cmd.torque, arm.torque)]
    ranges = (arm.theta1_range, problem.theta2_limits)
    for j in range(2):
        for i, (label, data, limit) in enumerate(rows):
            ax = axes[i, j]
            ax.plot(cmd.t, data[:, j], color="C0", lw=1.4, gid=f"{label.split()[0]}_{j + 1}")
            if limit is not None:
                for sgn in (-1, 1):
                    ax.axhline(sgn * limit[j], color="C3", ls="--", lw=0.9, gid=f"limit_{label.split()[0]}_{j + 1}")
            else:
                for v in ranges[j]:
                    ax.axhline(v, color="C3", ls="--", lw=0.9, gid=f"limit_position_{j + 1}")
            ax.axvline(cmd.t_hit, color="k", ls=":", lw=1.0, gid="hit")
            ax.axvspan(cmd.swing_start - cmd.t0, cmd.t_hit, color="C2", alpha=0.08)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(label)
        axes[0, j].set_title(f"planar theta{j + 1} (WAM joint {2 if j == 0 else 4})")
        axes[-1, j].set_xlabel("t [s] (file time)")
    fig.suptitle(f"{problem.name}: {cmd.generator} swing (green) to the hit at t = {cmd.t_hit:.3f} s (dotted), "
                 f"follow-through to rest\npeak bat-tip speed {cmd.peak_tip_speed:.2f} m/s "
                 f"(WAM safety default 1.0 m/s); checks {'passed' if cmd.ok else 'FAILED: ' + ', '.join(cmd.failed())}",
                 fontsize=10)
    return fig


def plot_simulation(problem, results: dict, throws) -> Figure:
    """Closed-loop results: the target errors per mode (Table II's 0.1 and 0.3 m marked), and
    one throw's estimated against true flight with the arm at the hit."""
    import math as _m

    from bat_opt.sim.closed_loop import CLOSE, SUCCESS

    fig = Figure(figsize=(12, 4.8), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    bins = np.linspace(0.0, 0.4, 41)
    for k, (mode, outs) in enumerate(results.items()):
        errs = [min(o.target_error, 0.399) for o in outs if o.planned and _m.isfinite(o.target_error)]
        ax.hist(errs, bins=bins, alpha=0.55, label=f"{mode} ({len(errs)} hits)", color=f"C{k}", gid=f"hist_{mode}")
    for v, name in ((SUCCESS, "success"), (CLOSE, "close")):
        ax.axvline(v, color="k", ls=":", lw=1)
        ax.text(v, ax.get_ylim()[1] * 0.95, f" {name} < {v} m", fontsize=8, va="top")
    ax.set_xlabel("distance of the object from the target [m]")
    ax.set_ylabel("throws")
    ax.set_title("target errors per mode (errors beyond 0.4 m in the last bin)")
    ax.legend()
    mode, outs = next(iter(results.items()))
    pick = next((o for o in outs if o.planned), None)
    if pick is not None:
        h = throws[pick.index]
        ts = np.linspace(0.0, pick.t_hit, 200)
        truth = h.flight()
        x, y = truth.at(ts)[:2]
        ax2.plot(x, y, color="C0", label="true flight (drag)", gid="truth")
        est = np.array([f.estimate[:2] for f in pick.frames])
        if len(est):
            ax2.plot(est[:, 0], est[:, 1], ".", ms=3, color="C1", label="filter estimate per frame", gid="estimate")
        if pick.swing is not None:
            arm = problem.arm
            tip = np.array([bat_point(arm, q1, q2, arm.l2 + arm.lb) for _, q1, q2 in pick.swing])
            ax2.plot(tip[:, 0], tip[:, 1], color="C2", lw=1.2, label="bat tip during the swing", gid="swing")
            for _, q1, q2 in pick.swing[::13]:
                _draw_arm(ax2, arm, q1, q2, faint=True)
        if pick.executed:
            _draw_arm(ax2, problem.arm, *pick.executed[0], label="arm at the hit (executed)")
        ax2.plot(*problem.task.target, "x", color="C3", ms=10, mew=2, label="target")
        ax2.set_aspect("equal")
        ax2.set_title(f"throw {pick.index} ({mode}): planned at t = {pick.t_plan:.3f} s, hit at {pick.t_hit:.3f} s,"
                      f" {pick.category}", fontsize=9)
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3)
    fig.suptitle(f"{problem.name}: closed-loop batting", fontsize=10)
    return fig
