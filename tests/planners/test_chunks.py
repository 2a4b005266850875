"""Scans are evaluated in chunks of hit times so that memory stays bounded (candidates.time_chunks);
the plans must not depend on the chunk size. Catches: a min-energy scan that keeps the first
chunk's optimum, elimination counts taken from the wrong chunk, starts merged per chunk instead
of per group."""

import dataclasses

import pytest

from bat_opt import candidates, default_problem, load_problem, solve
from bat_opt.candidates import contacts_per_time, scan_times, time_chunks

from conftest import EXAMPLES


def _fields(plan):
    d = dataclasses.asdict(plan)
    for k in ("solve_time_s", "solver_state"):
        d.pop(k)
    return d


PROBLEMS = [default_problem(), load_problem(EXAMPLES / "fig8b_hexagon.toml"), load_problem(EXAMPLES / "capsule.toml")]


@pytest.mark.parametrize("problem", PROBLEMS, ids=lambda p: p.name)
@pytest.mark.parametrize("planner", ["discretised", "discretised-min-energy", "nlp-free-time"])
def test_plans_do_not_depend_on_the_chunk_size(monkeypatch, problem, planner):
    whole = solve(problem, planner)
    # one or three hit times per chunk
    for per_chunk in (1, 3):
        monkeypatch.setattr(candidates, "MAX_CHUNK_CONTACTS", per_chunk * contacts_per_time(problem))
        chunked = solve(problem, planner)
        assert _fields(chunked) == _fields(whole), per_chunk


def test_chunks_cover_the_scan_in_order_and_respect_the_bound(monkeypatch):
    P = default_problem()
    times, _ = scan_times(P)
    monkeypatch.setattr(candidates, "MAX_CHUNK_CONTACTS", 7 * 400 + 5)
    chunks = time_chunks(P, times)
    assert [len(c) for c in chunks[:-1]] == [7] * (len(chunks) - 1) and 1 <= len(chunks[-1]) <= 7
    assert list(map(float, (t for c in chunks for t in c))) == list(map(float, times))
    assert max(len(c) for c in time_chunks(P, times, most=4)) == 4
