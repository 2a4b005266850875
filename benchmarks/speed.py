"""Benchmark: the planners' speed, side by side in one process, with the machine's noise, and the
behaviour comparison of the NLP solvers (issue 10).

Run:  MPLBACKEND=Agg python benchmarks/speed.py
      (BAT_OPT_QUICK=1: a few problems, throws and repetitions -- a smoke test of the script,
      tests/test_benchmarks.py)

Problems: those of ``bat-opt compare --random 300 --seed 11`` (bat_opt.analysis.random_problems,
as compare makes them). Every solver is built before anything is timed (the planners'
``prepare``), so no CasADi construction or compilation happens inside a timed call, except in
the CLI one-shot rows, which time a fresh process and say so. Times are wall times
(time.perf_counter) and CPU times of the calling thread (time.thread_time), in one process;
configurations are interleaved problem by problem so that a slow spell of the shared machine
hits all of them alike.

Sections:
  * noise: a fixed small workload (the nlp at the default problem's hit time, Ipopt) repeated
    in blocks at the start and at the end; the spread of the block medians is the noise;
  * nlp at the discretised planner's hit time: ipopt against sqp (with its Ipopt fall-back);
  * discretised: one plan at a fixed hit time (the default sampling) and the earliest-time scan,
    with the compiled kernels (bat_opt.kernels, the default) and with numpy (BAT_OPT_KERNELS=0);
  * nlp-free-time: where a plan exists and where none does, both solvers;
  * closed loop: planning time per frame (bat_opt.sim.closed_loop.run_throw), discretised and nlp,
    kernels and numpy;
  * CLI one-shot: ``bat-opt solve --planner nlp`` in a fresh process (subprocess), wall time, also
    with an empty cache (the first run, which compiles the kernels);
  * behaviour: the discretised planner's kernels against numpy (same statuses and hit times,
    energies within 1e-9 J), and statuses equal and energies within 1e-6 J of the Ipopt
    reference for the NLPs, every problem.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import casadi  # noqa: E402

from bat_opt import default_problem, kernels, solve  # noqa: E402
from bat_opt.analysis.random_problems import random_problems  # noqa: E402
from bat_opt.planners import get_planner  # noqa: E402
from formulations import _compiled  # noqa: E402
from formulations._nlp import build  # noqa: E402
from formulations._solve import prepare, structure  # noqa: E402

QUICK = os.environ.get("BAT_OPT_QUICK") == "1"
PROBLEMS = 12 if QUICK else 300
SEED = 11
NOISE_BLOCKS, NOISE_RUNS = (2, 3) if QUICK else (10, 20)
THROWS = 1 if QUICK else 4
CLI_RUNS = 2 if QUICK else 10
ENERGY_TIE = 1e-6   # J: the bound against the Ipopt reference
DISCRETISED_TIE = 1e-9   # J: the bound for the discretised planner, kernels against numpy
SOLVERS = ("ipopt", "sqp")
#: the fixed-time configurations: (label, solver, compiled NLP functions)
NLP_CONFIGS = (("ipopt", "ipopt", False), ("sqp", "sqp", False), ("sqp, compiled", "sqp", True))


@contextlib.contextmanager
def switch(env: str, on: bool = True):
    """The environment switch ``env`` set to "1" (on) or "0" (off) for the block, restored after."""
    old = os.environ.get(env)
    os.environ[env] = "1" if on else "0"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(env, None)
        else:
            os.environ[env] = old


def compiled_functions(on: bool = True):
    """formulations._compiled's switch (BAT_OPT_COMPILE) on or off for the block."""
    return switch(_compiled.ENV, on)


def kernels_on(on: bool = True):
    """bat_opt.kernels' switch (BAT_OPT_KERNELS) on (the default) or off (numpy) for the block."""
    return switch(kernels.ENV, on)


def timed(fn):
    """(result, wall [s], thread CPU [s]) of one call."""
    c0, t0 = time.thread_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.thread_time() - c0


def stats(x) -> str:
    """median / p95 [ms] of times [s] (and how many)."""
    x = np.asarray([v for v in x if math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return "| - | - | 0 |"
    med, p95 = np.percentile(x, [50, 95]) * 1e3
    return f"| {med:.3f} | {p95:.3f} | {len(x)} |"


def row(what, wall, cpu, note=""):
    print(f"| {what} {stats(wall)} {stats(cpu).strip('| ').split(' | ')[0]} | "
          f"{np.percentile(cpu, 95) * 1e3 if len(cpu) else math.nan:.3f} | {note} |")


def noise_blocks(label):
    """Block medians [ms] (wall, CPU) of a fixed workload: the nlp (Ipopt) on the default problem
    at 0.38 s; prints one row per clock."""
    P = default_problem()
    walls, cpus = [], []
    for _ in range(NOISE_BLOCKS):
        t = [timed(lambda: solve(P, "nlp", hit_time=0.38, solver="ipopt"))[1:] for _ in range(NOISE_RUNS)]
        walls.append(np.median([w for w, _ in t]) * 1e3)
        cpus.append(np.median([c for _, c in t]) * 1e3)
    for clock, meds in (("wall", np.array(walls)), ("CPU", np.array(cpus))):
        print(f"| {label}, {clock} | {np.median(meds):.3f} | {meds.min():.3f} | {meds.max():.3f} | "
              f"{(meds.max() - meds.min()) / np.median(meds) * 100:.0f} % |")
    return np.array(walls), np.array(cpus)


def main():
    problems = random_problems(PROBLEMS, SEED, version=1)
    disc, nlp, ft = get_planner("discretised"), get_planner("nlp"), get_planner("nlp-free-time")
    compile_s = time.perf_counter()
    for P in problems:   # every solver of every structure built (and compiled) before anything is timed
        nlp.prepare(P)
        ft.prepare(P)
        prepare(P, True, "sqp")
        with compiled_functions():
            build(structure(P, False), "sqp")
    compile_s = time.perf_counter() - compile_s
    solve(default_problem(), "nlp", hit_time=0.38, solver="ipopt")
    print(f"Speed of the planners on the {PROBLEMS} problems of `bat-opt compare --random {PROBLEMS} --seed {SEED}`, "
          f"one process, on {platform.machine()} ({os.cpu_count()} CPUs, shared), Python {platform.python_version()}, "
          f"numpy {np.__version__}, CasADi {casadi.__version__}. Solvers built before timing.\n")
    print("Noise: the nlp (Ipopt) on the default problem at t = 0.38 s, "
          f"{NOISE_BLOCKS} blocks of {NOISE_RUNS} runs; median of each block [ms]\n")
    print("| when | median of blocks | min | max | spread (max - min) / median |")
    print("|---|---:|---:|---:|---:|")
    before = noise_blocks("before")

    # --- fixed hit time: discretised and nlp, interleaved problem by problem -------------------
    t_fix = {(what, on): ([], []) for what in ("disc", "scan", "nlp") for on in (True, False)}
    t_fix.update({c[0]: ([], []) for c in NLP_CONFIGS})
    plans, disc_plans = {}, {}
    for k, P in enumerate(problems):
        for on in (False, True):      # numpy, then the kernels (whose plan the rest starts from)
            with kernels_on(on):
                d, w, c = timed(lambda: disc.solve(P))
            t_fix[("scan", on)][0].append(w), t_fix[("scan", on)][1].append(c)
            disc_plans[(k, "scan", on)] = d
        if not d.ok:
            continue
        for on in (False, True):
            with kernels_on(on):
                f, w, c = timed(lambda: disc.solve(P, disc.Options(hit_time=d.t_hit)))
            t_fix[("disc", on)][0].append(w), t_fix[("disc", on)][1].append(c)
            disc_plans[(k, "fixed", on)] = f
        with kernels_on(False):
            plan, w, c = timed(lambda: solve(P, "nlp", hit_time=d.t_hit, solver="sqp"))
        t_fix[("nlp", False)][0].append(w), t_fix[("nlp", False)][1].append(c)
        plans[(k, "nlp (sqp, numpy)", "sqp")] = plan
        for label, s, on in NLP_CONFIGS:
            with compiled_functions(on):
                plan, w, c = timed(lambda: solve(P, "nlp", hit_time=d.t_hit, solver=s))
            t_fix[label][0].append(w), t_fix[label][1].append(c)
            plans[(k, "nlp" if label in SOLVERS else f"nlp ({label})", s if label in SOLVERS else "sqp")] = plan

    # --- free time, where a plan exists and where none does -----------------------------------
    t_ft = {(s, ok): ([], []) for s in SOLVERS for ok in (True, False)}
    for k, P in enumerate(problems):
        for s in SOLVERS:
            plan, w, c = timed(lambda: solve(P, "nlp-free-time", solver=s))
            plans[(k, "nlp-free-time", s)] = plan
            t_ft[(s, plan.ok)][0].append(w), t_ft[(s, plan.ok)][1].append(c)

    print("\nTimes [ms]: wall (median, p95, count) and CPU of the thread (median, p95)\n")
    print("| configuration | wall median | wall p95 | n | CPU median | CPU p95 | note |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for on in (True, False):
        how = "compiled kernels (default)" if on else "numpy (BAT_OPT_KERNELS=0)"
        row(f"discretised, one hit time (400 samples), {how}", *t_fix[("disc", on)], "at the scan's hit time")
        row(f"discretised, earliest-time scan, {how}", *t_fix[("scan", on)], "every problem")
    row("nlp, sqp, numpy candidates (BAT_OPT_KERNELS=0)", *t_fix[("nlp", False)], "at the scan's hit time")
    for label, _, on in NLP_CONFIGS:
        row(f"nlp, {label}", *t_fix[label], "at the scan's hit time: starts, solve(s), re-simulation"
            + (f"; compiled before timing (all structures: {compile_s:.1f} s with the builds; "
               f"cached in {_compiled.cache_dir()})" if on else ""))
    for s in SOLVERS:
        for ok in (True, False):
            row(f"nlp-free-time, {s}, {'a plan' if ok else 'no plan'}", *t_ft[(s, ok)], "")

    # --- closed loop ---------------------------------------------------------------------------
    from bat_opt.sim import closed_loop, world
    from bat_opt.problem import load_problem
    P0 = load_problem(ROOT / "examples" / "fig8a_pingpong.toml").with_task(hit_time=None)
    rng = np.random.default_rng(3)
    hand = world.random_hand_throws(rng, THROWS, around=P0)
    print()
    print("| closed loop, planning per frame | median | p95 | frames | throws planned |")
    print("|---|---:|---:|---:|---:|")
    for planner, on in (("discretised", True), ("discretised", False), ("nlp", True), ("nlp", False)):
        S = closed_loop.LoopSettings(planner=planner)
        get_planner(planner).prepare(P0)
        times, planned = [], 0
        with kernels_on(on):
            for i, h in enumerate(hand):
                o = closed_loop.run_throw(P0, h, S, 1000 + i, i)
                times += o.planning_times
                planned += o.planned
        x = np.array(times) * 1e3
        how = "" if on else ", numpy"
        print(f"| {planner}{how} (fig8a ball, {THROWS} throws) | {np.median(x):.3f} | {np.percentile(x, 95):.3f} | "
              f"{len(x)} | {planned} |")

    # --- CLI one-shot ------------------------------------------------------------------------------
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    print()
    print("| CLI one-shot, fresh process (includes building the solvers) | wall median [s] | wall p95 [s] | "
          "reported solve time median [ms] | runs |")
    print("|---|---:|---:|---:|---:|")
    empty = Path(os.environ.get("TMPDIR", "/tmp")) / f"bat_opt_speed_cache_{os.getpid()}"
    for argv, env_extra in ((["solve", "--planner", "nlp", "--json"], {}),
                            (["solve", "--planner", "nlp", "--json"], {_compiled.ENV: "1"}),
                            (["solve", "--planner", "nlp", "--json"], {kernels.ENV: "0"}),
                            (["solve", "--planner", "nlp", "--json", "--solver", "ipopt"], {}),
                            (["solve", "--json"], {}),
                            (["solve", "--json"], {"BAT_OPT_CACHE_DIR": "EMPTY"})):
        walls, reported = [], []
        for run in range(CLI_RUNS):
            extra = dict(env_extra)
            if extra.get("BAT_OPT_CACHE_DIR") == "EMPTY":   # a first run: nothing compiled yet
                extra["BAT_OPT_CACHE_DIR"] = str(empty / str(run))
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "bat_opt", *argv], capture_output=True, text=True,
                               env={**env, **extra}, cwd=ROOT)
            walls.append(time.perf_counter() - t0)
            reported.append(json.loads(r.stdout)["solve_time_s"] if r.returncode == 0 else math.nan)
        where = {_compiled.ENV: " (BAT_OPT_COMPILE=1, library cached)", kernels.ENV: " (BAT_OPT_KERNELS=0)",
                 "BAT_OPT_CACHE_DIR": " (empty cache: compiles the kernels first)"}.get(next(iter(env_extra), ""), "")
        print(f"| `bat-opt {' '.join(argv)}`{where} | {np.median(walls):.3f} | {np.percentile(walls, 95):.3f} | "
              f"{np.median(reported) * 1e3:.1f} | {len(walls)} |")

    # --- behaviour -----------------------------------------------------------------------------
    print()
    print("| behaviour, discretised: kernels against numpy | problems | same status | same hit time "
          "| energies within 1e-9 J | max abs dE [J] |")
    print("|---|---:|---:|---:|---:|---:|")
    for what in ("scan", "fixed"):
        keys = sorted(k for (k, w, on) in disc_plans if w == what and on)
        a = lambda k: disc_plans[(k, what, True)]
        b = lambda k: disc_plans[(k, what, False)]
        same = sum(a(k).status is b(k).status for k in keys)
        same_t = sum(a(k).t_hit == b(k).t_hit or (math.isnan(a(k).t_hit) and math.isnan(b(k).t_hit)) for k in keys)
        both = [k for k in keys if a(k).ok and b(k).ok]
        dE = [abs(a(k).energy - b(k).energy) for k in both]
        print(f"| {'earliest-time scan' if what == 'scan' else 'one hit time'} | {len(keys)} | {same} | {same_t} | "
              f"{sum(d <= DISCRETISED_TIE for d in dE)} of {len(both)} | {max(dE, default=0.0):.1e} |")
    print()
    print("| behaviour against the Ipopt reference | problems | same status | energies within 1e-6 J "
          "| max abs dE [J] | sqp's point kept (no fall-back) |")
    print("|---|---:|---:|---:|---:|---:|")
    for planner, ref in (("nlp", "nlp"), ("nlp (sqp, compiled)", "nlp"), ("nlp (sqp, numpy)", "nlp"),
                         ("nlp-free-time", "nlp-free-time")):
        keys = [k for k in range(len(problems)) if (k, ref, "ipopt") in plans]
        ip = lambda k: plans[(k, ref, "ipopt")]
        sq = lambda k: plans[(k, planner, "sqp")]
        same = sum(ip(k).status is sq(k).status for k in keys)
        both = [k for k in keys if ip(k).ok and sq(k).ok]
        dE = [abs(sq(k).energy - ip(k).energy) for k in both]
        within = sum(d <= ENERGY_TIE for d in dE)
        own = sum(sq(k).solver == "sqpmethod" for k in both)
        print(f"| {planner} | {len(keys)} | {same} | {within} of {len(both)} | "
              f"{max(dE, default=0.0):.1e} | {own} of {len(both)} |")

    print()
    print("| when | median of blocks | min | max | spread (max - min) / median |")
    print("|---|---:|---:|---:|---:|")
    after = noise_blocks("after")
    print()
    for j, clock in enumerate(("wall", "CPU")):
        allm = np.concatenate([before[j], after[j]])
        print(f"Noise over all {len(allm)} blocks, {clock}: median {np.median(allm):.3f} ms, range {allm.min():.3f}-"
              f"{allm.max():.3f} ms ({(allm.max() - allm.min()) / np.median(allm) * 100:.0f} %).")
    print("Differences between configurations smaller than this spread are not resolved.")


if __name__ == "__main__":
    main()
