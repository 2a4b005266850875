"""The closed loop: target-error histograms per mode (Table II's categories, Sec. V) and one throw's flight."""

from __future__ import annotations


import numpy as np
from matplotlib.figure import Figure

from bat_opt.model.arm import bat_point

from bat_opt.plotting.common import draw_arm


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
                draw_arm(ax2, arm, q1, q2, faint=True)
        if pick.executed:
            draw_arm(ax2, problem.arm, *pick.executed[0], label="arm at the hit (executed)")
        ax2.plot(*problem.task.target, "x", color="C3", ms=10, mew=2, label="target")
        ax2.set_aspect("equal")
        ax2.set_title(f"throw {pick.index} ({mode}): planned at t = {pick.t_plan:.3f} s, hit at {pick.t_hit:.3f} s,"
                      f" {pick.category}", fontsize=9)
        ax2.legend(fontsize=8)
        ax2.grid(alpha=0.3)
    fig.suptitle(f"{problem.name}: closed-loop batting", fontsize=10)
    return fig
