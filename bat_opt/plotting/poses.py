"""Fig. 5(a): the feasible arm poses (theta1, theta2) over a range of hit times, both Theta_2 branches.

The feasible poses are those of Sec. III-A to III-C: inverse kinematics (16)-(21) on the contacts
(22)-(23) that satisfy the task conditions (13), (14).
"""

from __future__ import annotations


import numpy as np
from matplotlib.colors import Normalize
from matplotlib.cm import ScalarMappable
from matplotlib.figure import Figure
from matplotlib.lines import Line2D


from bat_opt.errors import InvalidArgument
from bat_opt.candidates import evaluate
from bat_opt.plotting.common import C_TARGET, CMAP, C_CONTACT, BRANCH_MARKERS, draw_arm, sampling_noun, outline_at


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
    P = problem if samples is None else problem.with_settings(samples=int(samples))
    arm = P.arm
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.size == 0:
        raise InvalidArgument("plot_poses: times must not be empty")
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
    ax.set_title(f"feasible arm poses at {when} ({P.contact_samples} {sampling_noun(P)})", fontsize=9)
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
                draw_arm(ax2, arm, th1[j], th2[j], faint=True, color=col, gid=f"arm_{k}", zorder=1.5)
            ox, oy = outline_at(P, x, y, ang)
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
