"""The registry of planners by name: every planner maps (problem, **options) to a Plan."""

from __future__ import annotations

from bat_opt.planners import discretised


def _discretised(problem, hit_time=None, policy=None, max_hit_times=None, scan_from=0.0, **_):
    return discretised.plan(problem, hit_time=hit_time, policy=policy, max_hit_times=max_hit_times,
                            scan_from=scan_from)


def _nlp(problem, hit_time=None, **options):
    from formulations import hit_state

    return hit_state.solve(problem, hit_time=hit_time, **options)


def _nlp_free_time(problem, **options):
    from formulations import free_time

    options.pop("hit_time", None)
    return free_time.solve(problem, **options)


PLANNERS = {"discretised": _discretised, "nlp": _nlp, "nlp-free-time": _nlp_free_time}


def get_planner(name: str):
    try:
        return PLANNERS[name]
    except KeyError:
        raise ValueError(f"planner {name!r}: expected one of {', '.join(PLANNERS)}") from None
