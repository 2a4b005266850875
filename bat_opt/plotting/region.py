"""Fig. 6(a): the region of feasible states (theta1, theta1_dot) at one hit time, its constraint curves, eta_c and the plans.

The region is that of Sec. III-D ((25), (26), (31) and Omega), eta_c that of Sec. III-E.
"""

from __future__ import annotations

import textwrap

import numpy as np
from contourpy import contour_generator
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch


from bat_opt.candidates import evaluate
from bat_opt.model.swing import timing_bounds, timing_terms
from bat_opt.planners import get_planner
from bat_opt.plotting.common import C_TARGET, fmt, finite, sampling_noun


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
    bat_opt.model.swing.timing_bounds; the terms ``L`` (2, ...) and ``R`` (3, ...) of its max and min;
    ``ok`` -- (26), (31), Omega_1 and Omega_2 hold, as the planner tests them -- and ``margin``,
    dimensionless, continuous away from the poles of r_k and >= 0 exactly where ``ok`` is (for
    the filled contour).
    """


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
    (bat_opt.candidates.evaluate), grouped by branch, arm configuration (20) and root of (12)
    into runs along which theta1 varies smoothly. For each pose, theta1_dot is gridded over
    Omega_1 with ``theta1_dot_points`` values and every grid point is tested as the planner
    tests it: (26), (31) (bat_opt.model.swing.timing_bounds, with Delta theta_k from the start pose and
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
        if p.ok and finite(p.theta[0], p.theta_dot[0]):
            other_time = not (finite(p.t_hit) and abs(float(p.t_hit) - hit_time) <= 1e-9)
            label = f"{name}: E = {fmt(p.energy)} J at ({fmt(p.theta[0])}, {fmt(p.theta_dot[0])})"
            if other_time:
                label += f", hit at t = {fmt(p.t_hit)} s"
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
        marked = [float(p.theta[0]) for p in plans if p.ok and finite(p.theta[0])]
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
            discretised = get_planner("discretised")
            fail = discretised.solve(P, discretised.Options(hit_time=hit_time))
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
    n_c, noun = P.contact_samples, sampling_noun(P)
    ax.set_title(f"feasible states $(\\theta_1, \\dot\\theta_1)$ at hit time t = {hit_time:.3f} s: {found}\n"
                 f"impact model {P.model.impact}, energy model {P.model.energy}, "
                 f"$\\tau_p$ = {P.task.planning_latency:g} s, {n_c} {noun}", fontsize=9)
    if P.name:
        fig.suptitle(P.name, fontsize=10)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9,
              title=r"$r_k = \Delta\theta_k / \dot\theta_k$", title_fontsize=8)
    return fig
