"""What the figures share: colours, number formatting, drawing the arm and the object."""

from __future__ import annotations

import math

import numpy as np

from bat_opt.model.backend import rotate
from bat_opt.model.arm import bat_point, link_dirs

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


def fmt(v, spec=".3f", unit=""):
    """``v`` formatted with ``spec`` and followed by ``unit``, or "n/a" if it is not a finite number."""
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return f"{v:{spec}}{unit}" if math.isfinite(v) else "n/a"


def finite(*vals) -> bool:
    """Whether every value converts to a finite float (False for None, NaN, inf or non-numbers)."""
    try:
        return all(math.isfinite(float(v)) for v in vals)
    except (TypeError, ValueError):
        return False


def arm_points(arm, theta1, theta2):
    """J1, J2, the bat's near end (a = l2) and its far end (a = l2 + lb), as (x, y) pairs [m],
    for the joint angles theta1, theta2 [rad]."""
    (c1, s1), _ = link_dirs(theta1, theta2)
    j2 = (arm.l1 * c1, arm.l1 * s1)
    near = bat_point(arm, theta1, theta2, arm.l2)
    far = bat_point(arm, theta1, theta2, arm.l2 + arm.lb)
    return (0.0, 0.0), tuple(map(float, j2)), tuple(map(float, near)), tuple(map(float, far))


def draw_arm(ax, arm, theta1, theta2, *, faint=False, label=None, gid="arm", color=None, zorder=3):
    """Draw link 1, link 2 and the bat at theta1, theta2 [rad] on the axes ``ax`` (``faint``: the
    dashed style of a reference pose); returns (arm line, bat line)."""
    j1, j2, near, far = arm_points(arm, theta1, theta2)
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


def sampling_noun(problem) -> str:
    """What the problem's contact sampling count counts."""
    return {"vertex_normals": "normals per vertex"}.get(problem.object.shape.sampling, "contact samples per time")


def outline_at(problem, x, y, angle):
    """The object's boundary (ox, oy) [m] in the world frame, centred at (x, y) [m] and rotated
    by angle [rad]."""
    xy = np.asarray(problem.object.shape.outline(), dtype=float)
    ox, oy = rotate(float(angle), xy[:, 0], xy[:, 1])
    return x + ox, y + oy


def incoming_end(problem, plan) -> float:
    """Time [s] up to which the incoming flight is drawn: the plan's hit time, else the task's,
    else the end of the reach window, else when the object has fallen well below the target
    (between 0.1 and 2 s)."""
    if finite(plan.t_hit) and plan.t_hit > 0:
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
