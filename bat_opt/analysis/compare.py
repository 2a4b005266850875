"""``bat-opt compare``: the planners side by side on the same problems, in the same run.

For each problem the discretised planner scans hit times as Algorithm 1 does (policy
"earliest"); the ``nlp`` (hit_state) formulation solves at the hit time that scan chose, so the
two energies compare states at the same hit time; ``nlp-free-time`` also frees the hit time and
is compared with the discretised ``min-energy`` scan, the best the discretisation offers over all
hit times. Solve times are wall times of each planner call; ``discretised`` is also timed at its
chosen hit time alone (``time_fixed_s``), the like-for-like reference for ``nlp``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from bat_opt.model.constants import TARGET_TOL
from bat_opt.parallel import SCHEDULER_LOCAL, run_tasks
from bat_opt.plan import json_value
from bat_opt.planners import get_planner, make_options

#: energies closer than this count as equal [J] (the acceptance bound of the NLP issue)
ENERGY_TIE = 1e-6
#: how a comparison names its reference planner
REFERENCE_LABELS = {"discretised": "discretised, earliest hit time",
                    "discretised-min-energy": "discretised, min-energy over the scan"}


@dataclass
class Row:
    """One row of a comparison: a planner's answer on one problem (energy [J], times [s])."""
    problem: str
    planner: str
    status: str
    energy: float
    t_hit: float
    target_error: float
    solve_time_s: float
    time_fixed_s: float = math.nan   # discretised: at its chosen hit time alone
    iterations: int = 0
    solver_status: str = ""
    starts: int = 0
    reason: str = ""


def _row(name, planner, plan, fixed=math.nan):
    return Row(name, planner, plan.status.value, plan.energy, plan.t_hit, plan.target_error, plan.solve_time_s,
               fixed, plan.iterations, plan.solver_status, plan.starts, "" if plan.ok else plan.reason[:200])


def _problem(args):
    """Every planner on one problem (a task of :func:`run`): (rows, plans)."""
    P, planners, starts, solver = args
    rows, plans = [], {}
    reference = get_planner("discretised")
    others = [get_planner(p) for p in planners if p != "discretised"]
    for planner in others:   # built once per structure and worker, before anything is timed
        planner.prepare(P)
    name = P.name or "problem"
    disc = reference.solve(P)
    fixed = math.nan
    if disc.ok:
        t0 = time.perf_counter()
        reference.solve(P, reference.Options(hit_time=disc.t_hit))
        fixed = time.perf_counter() - t0
    plans[(name, "discretised")] = disc
    if "discretised" in planners:
        rows.append(_row(name, "discretised", disc, fixed))
    for planner in others:
        fields = planner.Options.__dataclass_fields__
        opts = {"starts": starts} if "starts" in fields else {}
        if solver is not None and "solver" in fields:
            opts["solver"] = solver
        if planner.fixed_time:
            if not disc.ok:
                # it needs the hit time the scan chooses; there is none to solve at
                rows.append(Row(name, planner.name, disc.status.value, math.nan, math.nan, math.nan, math.nan,
                                reason="not run: the discretised scan chose no hit time"))
                continue
            opts["hit_time"] = disc.t_hit
        plan = planner.solve(P, make_options(planner, **opts))
        plans[(name, planner.name)] = plan
        rows.append(_row(name, planner.name, plan))
    return rows, plans


def run(problems, planners=("discretised", "nlp"), starts: str = "branches", solver: str | None = None,
        progress: bool | str = True,
        scheduler: str = SCHEDULER_LOCAL, workers: int = 1):
    """Run the planners on every problem, one task per problem on ``scheduler``
    (:func:`bat_opt.parallel.run_tasks`, whose ``progress`` this is); returns (rows in problem
    order, plans) with plans[(problem, planner)]. ``solver``: the NLP planners' solver (None:
    their default). On Ctrl-C, run_tasks' Interrupted: :func:`merge` of its finished results is
    the comparison of the problems done."""
    return merge(run_tasks(_problem, [(P, tuple(planners), starts, solver) for P in problems], scheduler=scheduler,
                           workers=workers, progress=progress, desc="compare"))


def merge(results):
    """The (rows, plans) of :func:`run` from the per-problem results of its tasks."""
    rows, plans = [], {}
    for r, p in results:
        rows += r
        plans.update(p)
    return rows, plans


def _stats(x):
    x = np.asarray([v for v in x if math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return {"n": 0}
    q1, med, q3, p95 = np.percentile(x, [25, 50, 75, 95])
    return {"n": int(len(x)), "median": float(med), "p95": float(p95), "iqr": float(q3 - q1),
            "min": float(x.min()), "max": float(x.max())}


def summarize(rows, planners) -> dict:
    """Per planner: plans found, solve times [ms] and target errors [m]; per comparison
    (``compares_with`` of the registry): how often a planner is better, equal or worse in energy
    than its reference where the reference has a plan, and by how much [J]."""
    by = {}
    for r in rows:
        by.setdefault(r.planner, {})[r.problem] = r
    out = {"problems": len({r.problem for r in rows}), "planners": {}}
    for planner, rs in by.items():
        ok = [r for r in rs.values() if r.status == "ok"]
        out["planners"][planner] = {
            "found": len(ok), "of": len(rs),
            "solve_time_ms": {k: (v * 1e3 if k not in ("n",) else v) for k, v in _stats([r.solve_time_s for r in rs.values()]).items()},
            "max_target_error_m": max((r.target_error for r in ok), default=None),
            "within_target_tol": sum(r.target_error <= TARGET_TOL for r in ok),
        }
        if planner == "discretised":
            out["planners"][planner]["fixed_hit_time_ms"] = {
                k: (v * 1e3 if k != "n" else v) for k, v in _stats([r.time_fixed_s for r in rs.values()]).items()}

    def versus(planner, ref_rows, label):
        rs = by.get(planner, {})
        pairs = [(ref_rows[p], rs[p]) for p in rs if p in ref_rows and ref_rows[p].status == "ok"]
        if not pairs:
            return None
        d = [n.energy - r.energy for r, n in pairs if n.status == "ok"]
        return {
            "reference": label,
            "reference_found": len(pairs),
            "also_found": sum(n.status == "ok" for _, n in pairs),
            "better": sum(x < -ENERGY_TIE for x in d),
            "equal": sum(abs(x) <= ENERGY_TIE for x in d),
            "worse": sum(x > ENERGY_TIE for x in d),
            "energy_change_J": _stats(d),
            "worst_change_J": max(d) if d else None,
        }

    cmp = {}
    for planner in planners:
        p = get_planner(planner)
        for ref in p.compares_with:
            if ref not in by or planner not in by:
                continue
            key = f"{planner} vs {ref}"
            if p.fixed_time:
                cmp[key] = versus(planner, by[ref], f"{ref} (same hit time)")
                dt = _stats([r.time_fixed_s for r in by[ref].values()]).get("median")
                nt = _stats([r.solve_time_s for r in by[planner].values() if r.status == "ok"]).get("median")
                if cmp[key] and dt and nt:
                    cmp[key]["time_ratio_median"] = nt / dt
            else:
                cmp[key] = versus(planner, by[ref], REFERENCE_LABELS.get(ref, ref))
    out["comparisons"] = {k: v for k, v in cmp.items() if v}
    return out


def _ms(stats: dict, key: str, spec: str = "7.2f") -> str:
    """A statistic of solve times [ms], or "none" where nothing was timed."""
    v = stats.get(key)
    return f"{v:{spec}} ms" if v is not None and math.isfinite(v) else "none"


def format_summary(summary: dict) -> str:
    """The summary of :func:`summarize` as text, one line per planner and two per comparison."""
    lines = [f"{summary['problems']} problem(s)"]
    for name, s in summary["planners"].items():
        t = s["solve_time_ms"]
        line = (f"  {name:<24} found {s['found']:>4}/{s['of']:<4} solve time median {_ms(t, 'median')}, "
                f"p95 {_ms(t, 'p95')}, IQR {_ms(t, 'iqr', '6.2f')}")
        if "fixed_hit_time_ms" in s:
            line += f"; at its hit time alone median {_ms(s['fixed_hit_time_ms'], 'median', '.2f')}"
        if s["max_target_error_m"] is not None:
            line += f"; worst target error {s['max_target_error_m'] * 1e3:.2g} mm"
        lines.append(line)
    for name, c in summary.get("comparisons", {}).items():
        e = c["energy_change_J"]
        lines.append(f"  {name}: where the reference ({c['reference']}) found a plan ({c['reference_found']}), "
                     f"found {c['also_found']}; energy better {c['better']}, equal {c['equal']}, worse {c['worse']} "
                     f"(tie within {ENERGY_TIE:g} J)")
        if e.get("n"):
            lines.append(f"      energy change [J]: median {e['median']:+.4f}, min {e['min']:+.4f}, max {e['max']:+.4g}"
                         + (f"; solve time ratio (medians) {c['time_ratio_median']:.2f}" if "time_ratio_median" in c else ""))
    return "\n".join(lines)


def rows_as_dicts(rows):
    """The rows as JSON-ready dicts (NaN as None)."""
    return [json_value(asdict(r)) for r in rows]
