"""A parameter study's success rate against each swept parameter, with 95 % intervals."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def plot_sweep(rows, names) -> Figure:
    """One panel per swept parameter ``names``: the success rate of the planned throws [%] of
    every combination against that parameter's value, the other parameters as separate lines,
    with the 95 % Wilson interval as error bars. ``rows`` are bat_opt.analysis.sweep.run's."""
    fig = Figure(figsize=(5.0 * len(names), 3.8), layout="constrained")
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    for ax, name in zip(axes, names):
        others = [n for n in names if n != name]
        groups = {}
        for r in rows:
            groups.setdefault(tuple(r["params"][o] for o in others), []).append(r)
        for key, rs in groups.items():
            xs = [r["params"][name] for r in rs]
            numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
            pos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs))
            y = np.array([100 * r["success_rate"] for r in rs], dtype=float)
            lo = np.array([100 * r["ci95"][0] for r in rs], dtype=float)
            hi = np.array([100 * r["ci95"][1] for r in rs], dtype=float)
            label = ", ".join(f"{o}={v}" for o, v in zip(others, key)) or None
            ax.errorbar(pos, y, yerr=[y - lo, hi - y], marker="o", capsize=3, label=label)
            if not numeric:
                ax.set_xticks(pos, [str(x) for x in xs])
        ax.set_xlabel(name)
        ax.set_ylabel("success of planned throws [%]")
        ax.set_ylim(0, 100)
        ax.grid(True, alpha=0.3)
        if others:
            ax.legend(fontsize=7)
    fig.suptitle(f"success (< 0.1 m from the target) with 95 % intervals, {rows[0]['throws']} throws each",
                 fontsize=9)
    return fig
