"""Monte-Carlo runs on Dask: the answer for a seed does not depend on the number of workers or
the order in which tasks complete, and an external scheduler serves the same runs. Catches:
results gathered in completion order, seeds drawn per worker instead of per task, a worker that
cannot import the package."""

import json
import re
import socket
import subprocess
import sys
import time

import pytest

from conftest import EXAMPLES, run_cli

TIMING = re.compile(r"(solve_time|time_fixed|_ms$|time_ratio|planning_time)")


def without_timings(x):
    if isinstance(x, dict):
        return {k: without_timings(v) for k, v in x.items() if not TIMING.search(k)}
    if isinstance(x, list):
        return [without_timings(v) for v in x]
    return x


def _json(capsys, *argv):
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    return without_timings(json.loads(out))


def test_compare_is_the_same_on_one_and_two_workers(capsys):
    argv = ["compare", "--random", "8", "--seed", "4", "--planners", "discretised,nlp", "--json"]
    assert _json(capsys, *argv, "--workers", "1") == _json(capsys, *argv, "--workers", "2")


def test_simulate_is_the_same_on_one_and_two_workers(capsys):
    argv = ["simulate", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--throws", "4", "--seed", "3", "--mode",
            "replan", "--json"]
    one, two = _json(capsys, *argv, "--workers", "1"), _json(capsys, *argv, "--workers", "2")
    assert one == two and one["summaries"][0]["throws"] == 4


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_simulate_runs_on_an_external_scheduler(capsys, tmp_path):
    """A scheduler and one worker started here on localhost, as a cluster would be."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    py = sys.executable
    sched = subprocess.Popen([py, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        worker = subprocess.Popen([py, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1", "--nworkers", "1",
                                   "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        argv = ["simulate", EXAMPLES / "fig8a_pingpong.toml", "--ignore-hit-time", "--throws", "3", "--seed", "5",
                "--mode", "plan-once", "--json"]
        remote = _json(capsys, *argv, "--scheduler", addr)
        local = _json(capsys, *argv)
        assert remote == local
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()


@pytest.mark.parametrize("value, words", [("udp://x:1", "must be \"local\" or a scheduler address"),
                                          ("tcp://host:99999", "the port must be an integer in [1, 65535]")])
def test_a_bad_scheduler_address_is_one_line(capsys, value, words):
    code, _, err = run_cli(capsys, "compare", "--random", "1", "--scheduler", value)
    assert code == 2 and words in err


def test_a_two_worker_run_writes_nothing_on_standard_error():
    """A normal --workers 2 run, with port 8787 (Dask's default for the scheduler's HTTP server)
    taken, as another cluster on the machine would take it: standard error stays empty. Bugs
    caught: a "Port 8787 is already in use" warning, a heartbeat or comm traceback logged by a
    worker or the scheduler while the cluster shuts down."""
    with socket.socket() as s:
        try:
            s.bind(("0.0.0.0", 8787))
            s.listen()
        except OSError:
            pass   # taken already: by another cluster, which is the case in question
        r = subprocess.run([sys.executable, "-m", "bat_opt", "simulate", "--throws", "2", "--mode", "plan-once",
                            "--workers", "2"], capture_output=True, text=True)
    assert r.returncode == 0 and "2 throws" in r.stdout
    assert r.stderr == ""


def test_an_interrupt_keeps_the_finished_results_in_task_order():
    """run_tasks in this process, stopped by a KeyboardInterrupt in its third task: Interrupted
    carries the two results before it, in their places, and says which finished. Bug caught:
    the finished work dropped, or a task marked finished whose result is None."""
    from bat_opt.parallel import Interrupted, run_tasks

    with pytest.raises(Interrupted) as e:
        run_tasks(_stop_at_two, [0, 1, 2, 3], progress=False)
    assert e.value.results == [10, 11, None, None] and e.value.finished == [True, True, False, False]
    assert (e.value.done, e.value.total) == (2, 4) and isinstance(e.value, KeyboardInterrupt)


def _stop_at_two(i):
    if i == 2:
        raise KeyboardInterrupt
    return 10 + i
