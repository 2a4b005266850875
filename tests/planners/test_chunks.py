"""Scans are evaluated in chunks of hit times so that memory stays bounded (candidates.time_chunks);
the plans must not depend on the chunk size. Catches: a min-energy scan that keeps the first
chunk's optimum, elimination counts taken from the wrong chunk, starts merged per chunk instead
of per group."""

import dataclasses

import numpy as np
import pytest

from bat_opt import default_problem, load_problem, solve
from bat_opt.candidates import hit_times
from bat_opt.candidates import contacts_per_time, scan_times, time_chunks

from conftest import EXAMPLES


def _fields(plan):
    d = dataclasses.asdict(plan)
    for k in ("solve_time_s", "warm"):
        d.pop(k)
    return d


PROBLEMS = [default_problem(), load_problem(EXAMPLES / "fig8b_hexagon.toml"), load_problem(EXAMPLES / "capsule.toml")]


@pytest.mark.parametrize("problem", PROBLEMS, ids=lambda p: p.name)
@pytest.mark.parametrize("planner", ["discretised", "discretised-min-energy", "nlp-free-time"])
def test_plans_do_not_depend_on_the_chunk_size(monkeypatch, problem, planner):
    whole = solve(problem, planner)
    # one or three hit times per chunk
    for per_chunk in (1, 3):
        monkeypatch.setattr(hit_times, "MAX_CHUNK_CONTACTS", per_chunk * contacts_per_time(problem))
        chunked = solve(problem, planner)
        assert _fields(chunked) == _fields(whole), per_chunk


def test_chunks_cover_the_scan_in_order_and_respect_the_bound(monkeypatch):
    P = default_problem()
    times, _ = scan_times(P)
    monkeypatch.setattr(hit_times, "MAX_CHUNK_CONTACTS", 7 * 400 + 5)
    chunks = time_chunks(P, times)
    assert [len(c) for c in chunks[:-1]] == [7] * (len(chunks) - 1) and 1 <= len(chunks[-1]) <= 7
    assert list(map(float, (t for c in chunks for t in c))) == list(map(float, times))
    assert max(len(c) for c in time_chunks(P, times, most=4)) == 4


class _Held:
    """A flight that holds the object still at one state (x, y, angle) for 2 s: every hit time
    sees the same contacts, so once the swing budget admits the minimum-energy rate, later hit
    times tie with it to the last bit."""

    horizon = 2.0

    def __init__(self, x, y, angle):
        self.state = (x, y, angle)

    def at(self, t):
        z = 0.0 * np.asarray(t, dtype=float)
        x, y, angle = self.state
        return x + z, y + z, z, z, angle + z, z


def test_exact_ties_across_chunks_keep_the_earliest_hit_time(monkeypatch):
    """Bug caught: the min-energy scan's comparison across chunks written '<=' (a tie goes to the
    later chunk) where one argmin over the whole scan keeps the first: the plan would depend on the
    chunk size. The object held still where the default throw is at 0.38 s: hundreds of hit times
    share the least energy exactly; the plan is at the first of them (from the per-time minima
    of the candidates, one hit time at a time), whole and in chunks of 1 and 3 hit times."""
    from bat_opt.candidates import evaluate, state_energy

    P = default_problem()
    x, y, _, _, angle, _ = (float(v) for v in P.flight.at(0.38))
    Q = P.with_flight(_Held(x, y, angle))
    times, _ = scan_times(Q)
    per_time = []
    for t in times:
        st = evaluate(Q, [t])
        idx = np.nonzero(st.feasible)[0]
        per_time.append(float(np.min(state_energy(Q, st, idx))) if len(idx) else np.inf)
    per_time = np.array(per_time)
    ties = np.flatnonzero(per_time == per_time.min())
    assert len(ties) > 10 and ties[0] > 0
    first = float(times[ties[0]])
    whole = solve(Q, "discretised-min-energy")
    assert whole.ok and whole.t_hit == pytest.approx(first, abs=1e-12) and whole.energy == per_time.min()
    for per_chunk in (1, 3):
        monkeypatch.setattr(hit_times, "MAX_CHUNK_CONTACTS", per_chunk * contacts_per_time(Q))
        chunked = solve(Q, "discretised-min-energy")
        assert _fields(chunked) == _fields(whole), per_chunk
