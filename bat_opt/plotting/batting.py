"""Figs. 6(b) and 7: the batting configuration at the hit, the object's incoming and outgoing flight, the target.

The outgoing flight is the drag-free (11) from the plan's post-impact velocity (10) (Sec. II-C, IV).
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
from matplotlib.figure import Figure

from bat_opt.plan import Plan

from bat_opt.plotting.common import C_IN, C_OUT, C_TARGET, C_OBJECT, fmt, finite, draw_arm, outline_at, incoming_end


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
    draw_arm(ax, arm, q0[0], q0[1], faint=True, label="initial pose", gid="initial_pose", zorder=1)

    # incoming flight, t = 0 .. t_hit
    t_end = incoming_end(P, plan)
    t_in = np.linspace(0.0, t_end, 200)
    x_in, y_in = P.flight.at(t_in)[:2]
    (l_in,) = ax.plot(x_in, y_in, color=C_IN, lw=1.8, label="incoming")
    l_in.set_gid("incoming")
    x0, y0, _, _, ang0, _ = (float(v) for v in P.flight.at(0.0))
    ax.plot([x0], [y0], "o", color=C_IN, ms=4, zorder=4)
    ox, oy = outline_at(P, x0, y0, ang0)
    ax.plot(ox, oy, color=C_OBJECT, lw=0.8, alpha=0.35, zorder=2, gid="object_start")

    have_pose = finite(*plan.theta, plan.t_hit)
    if have_pose:
        th1, th2 = (float(v) for v in plan.theta)
        xh, yh, _, _, angh, _ = (float(v) for v in P.flight.at(plan.t_hit))
        # the object at impact
        ox, oy = outline_at(P, xh, yh, angh)
        ax.fill(ox, oy, color=C_OBJECT, alpha=0.15 if ok else 0.08, zorder=2)
        (l_obj,) = ax.plot(ox, oy, color=C_OBJECT, lw=1.5, alpha=1.0 if ok else 0.5, label="object at impact",
                           zorder=2.5)
        l_obj.set_gid("object")
        ax.plot([xh], [yh], "+", color=C_OBJECT, ms=8, zorder=4, gid="object_centre")
        # the arm at the hit (for a rejected plan: dashed red)
        if ok:
            draw_arm(ax, arm, th1, th2, label="arm at impact", gid="arm", zorder=3)
        else:
            draw_arm(ax, arm, th1, th2, faint=True, label="rejected pose", gid="arm", color=C_TARGET,
                      zorder=3)

        if ok and finite(*plan.contact_point, *plan.contact_normal):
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
        if ok and finite(*V, plan.flight_time):
            g = P.model.gravity
            t_out = np.linspace(0.0, float(plan.flight_time), 200)
            x_out = xh + float(V[0]) * t_out
            y_out = yh + float(V[1]) * t_out - 0.5 * g * t_out**2
            (l_out,) = ax.plot(x_out, y_out, color=C_OUT, lw=1.8, label="outgoing")
            l_out.set_gid("outgoing")
            w = float(plan.object_angular_velocity_after)
            if math.isfinite(w):
                ang_end = angh + w * float(plan.flight_time)
                ox, oy = outline_at(P, x_out[-1], y_out[-1], ang_end)
                ax.plot(ox, oy, color=C_OUT, lw=0.8, alpha=0.5, zorder=2, gid="object_end")

    # the target d
    dx, dy = (float(v) for v in P.task.target)
    (l_d,) = ax.plot([dx], [dy], "x", color=C_TARGET, ms=12, mew=2.5, ls="none", label="target d", zorder=7)
    l_d.set_gid("target")

    if ok:
        title = (f"{plan.planner}: hit at t = {fmt(plan.t_hit)} s, E = {fmt(plan.energy)} J, "
                 f"target error = {fmt(plan.target_error * 1e3 if finite(plan.target_error) else math.nan, '.3g')} mm")
        sub = (f"theta = ({fmt(plan.theta[0])}, {fmt(plan.theta[1])}) rad, "
               f"theta_dot = ({fmt(plan.theta_dot[0])}, {fmt(plan.theta_dot[1])}) rad/s")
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
