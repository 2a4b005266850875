"""The hit times of Algorithm 1's scan and their chunks (bounded memory per evaluation)."""

from __future__ import annotations

import numpy as np

from bat_opt.problem import Problem


#: contact samples evaluated at once, at most (hit times x contacts per hit time): the candidate
#: arrays of one chunk then take some tens of MB, whatever the sampling and the scan length
MAX_CHUNK_CONTACTS = 100_000


def contacts_per_time(problem: Problem) -> int:
    """Contact samples the object's shape gives at one hit time (its sampling setting)."""
    shape, s = problem.object.shape, problem.planner
    return int(shape.contacts(np.zeros(1), s.samples, s.vertex_normals)[0].shape[-1])


def time_chunks(problem: Problem, times, most: int | None = None) -> list:
    """``times`` split into consecutive chunks of at most ``most`` hit times and at most
    :data:`MAX_CHUNK_CONTACTS` contact samples, so that :func:`evaluate`'s memory is bounded. The
    candidates do not depend on the chunking: each hit time is evaluated on its own."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if len(times) <= 1:   # one hit time is one chunk (the fixed-time plans of the closed loop)
        return [times]
    step = max(1, MAX_CHUNK_CONTACTS // max(1, contacts_per_time(problem)))
    if most is not None:
        step = min(step, most)
    return [times[i:i + step] for i in range(0, len(times), step)]


def scan_times(problem: Problem):
    """Hit times of Algorithm 1: from the earliest the budget allows to the last in reach.

    Returns (times, reach interval or None).
    """
    P = problem
    window = P.reach_window()
    if window is None:
        return np.empty(0), None
    t_in, t_out = window
    dt = P.planner.time_step
    # a grid of whole time steps, so that hit times read as 0.385 rather than 0.3829...
    t0 = np.ceil(max(t_in, P.task.planning_latency + dt) / dt - 1e-9) * dt
    n = int(np.floor((t_out - t0) / dt + 1e-9)) + 1 if t_out >= t0 else 0
    return t0 + dt * np.arange(n), window
