"""A parameter study's success rate against each swept parameter, with 95 % intervals, and the
planned fraction the rate is counted over."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from bat_opt.problem import TABLES
from bat_opt.sim.worlds import WORLD_TABLES

#: the unit of every numeric problem and world key ("-": dimensionless), for the sweep's axes: the
#: unit each key declares (bat_opt.schema.Key); string and boolean keys (a category) have none
UNITS = {f"{table}.{name}": k.unit or "-" for tables in (TABLES, WORLD_TABLES) for table, t in tables.items()
         for name, k in t.keys.items() if k.kind not in ("str", "bool")}
#: markers and line styles of the series, in turn, so that series with equal values stay apart
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")
LINESTYLES = ("-", "--", ":", "-.")
#: the sideways offset between neighbouring series, as a fraction of the smallest step between
#: the swept values (of 1 on a category axis or with one value)
DODGE = 0.06


def axis_label(name: str, categorical: bool = False) -> str:
    """The x-axis label of swept key ``name``: with its unit from :data:`UNITS`, none for a
    category."""
    unit = UNITS.get(name)
    return name if categorical or unit is None else f"{name} [{unit}]"


def _distinct(xs) -> list:
    """The values in first-seen order, once each (lists too: a swept target is a list)."""
    out = []
    for x in xs:
        if x not in out:
            out.append(x)
    return out


def _numeric(xs) -> bool:
    return all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)


def plot_sweep(rows, names, series=()) -> Figure:
    """One column per swept parameter ``names``: the success rate of the planned throws [%] of
    every combination against that parameter's value, with its 95 % Wilson interval as error bars
    (top), and the fraction of the throws that had a plan [%] (bottom); the other parameters'
    combinations are separate series, each with its own marker and line style (markers only on
    a category axis) and moved sideways by a little (:data:`DODGE`) so that equal values do not
    hide one another. A legend names a
    series in the first panel where it has a point; a series without any point is in no legend.
    ``rows`` are bat_opt.analysis.sweep.run's; ``series`` names keys of their params that are not
    swept parameters but still tell series apart (the ``mode`` of a sweep under both modes)."""
    fig = Figure(figsize=(5.0 * len(names), 5.6), layout="constrained")
    axes = fig.subplots(2, len(names), squeeze=False, sharex="col", height_ratios=(2.0, 1.0))
    values = {name: _distinct(r["params"][name] for r in rows) for name in names}
    for col, name in enumerate(names):
        top, bottom = axes[0][col], axes[1][col]
        others = [n for n in names if n != name] + [n for n in series if n not in names]
        groups = {}
        for r in rows:
            groups.setdefault(tuple(r["params"][o] for o in others), []).append(r)
        numeric = _numeric(values[name])
        if numeric:
            v = np.unique(np.asarray(values[name], dtype=float))
            step = float(np.min(np.diff(v))) if len(v) > 1 else (abs(float(v[0])) or 1.0)
        else:
            step = 1.0
        dodge = min(DODGE, 0.5 / len(groups)) * step
        named = set()
        for i, (key, rs) in enumerate(groups.items()):
            xs = [r["params"][name] for r in rs]
            pos = np.asarray(xs, dtype=float) if numeric else np.array([values[name].index(x) for x in xs], float)
            pos = pos + (i - (len(groups) - 1) / 2) * dodge
            y = np.array([100 * r["success_rate"] for r in rs], dtype=float)
            lo = np.array([100 * r["ci95"][0] for r in rs], dtype=float)
            hi = np.array([100 * r["ci95"][1] for r in rs], dtype=float)
            frac = np.array([100 * r["planned"] / r["throws"] if r["throws"] else math.nan for r in rs], dtype=float)
            label = ", ".join(f"{o}={v}" for o, v in zip(others, key)) or None
            # categories are not joined by lines (there is nothing between them)
            style = dict(marker=MARKERS[i % len(MARKERS)], color=f"C{i % 10}", capsize=3,
                         linestyle=LINESTYLES[i % len(LINESTYLES)] if numeric else "none")
            has_rate = bool(np.isfinite(y).any())
            top.errorbar(pos, y, yerr=[y - lo, hi - y], label=label if has_rate else None, **style)
            if label and has_rate:
                named.add(label)
            late = label if label and label not in named and np.isfinite(frac).any() else None
            bottom.errorbar(pos, frac, label=late, **style)
        if not numeric:
            bottom.set_xticks(range(len(values[name])), [str(x) for x in values[name]])
        bottom.set_xlabel(axis_label(name, not numeric))
        top.set_ylabel("success of planned throws [%]")
        bottom.set_ylabel("planned [% of throws]")
        for ax in (top, bottom):
            ax.set_ylim(-4, 104)
            ax.grid(True, alpha=0.3)
            if ax.get_legend_handles_labels()[1]:
                ax.legend(fontsize=7)
    fig.suptitle(f"success (< 0.1 m from the target) of the planned throws with 95 % Wilson intervals,\n"
                 f"and the fraction of the throws planned; {rows[0]['throws']} throws each"
                 + ("; series moved sideways a little to stay apart" if len(names) > 1 or series else ""),
                 fontsize=9)
    return fig
