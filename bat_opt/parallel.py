"""Independent tasks (throws, problems, parameter combinations) on a Dask scheduler.

:func:`run_tasks` maps a function over tasks and returns the results in task order, whatever
the order in which they complete: ``scheduler="local"`` with one worker runs them in this process
(no cluster: debuggable, and the default for single runs); with N > 1 workers it starts an
embedded ``dask.distributed.LocalCluster`` of N single-threaded worker processes for the call;
an address ``tcp://HOST:PORT`` uses an existing scheduler and its workers (which need bat_opt
installed). Each task must carry its own seed, so that the results do not depend on the number
of workers or on which worker ran what. Work that a process caches (the NLP solvers, built once
per structure) is built once per worker process and reused by its later tasks.
"""

from __future__ import annotations

import logging
from typing import Callable, Sequence

from tqdm import tqdm

from bat_opt.extras import require

SCHEDULER_LOCAL = "local"
#: how long a connection to a scheduler address may take [s]
CONNECT_TIMEOUT = 10.0


class SchedulerError(RuntimeError):
    """The scheduler could not be reached or started; the message says which and why."""
#: the largest local cluster
MAX_WORKERS = 64


def check_scheduler(scheduler: str) -> str | None:
    """Why ``scheduler`` is not "local" or a ``tcp://HOST:PORT`` address, or None."""
    if scheduler == SCHEDULER_LOCAL:
        return None
    if not scheduler.startswith("tcp://") or ":" not in scheduler[len("tcp://"):]:
        return 'must be "local" or a scheduler address tcp://HOST:PORT'
    port = scheduler.rsplit(":", 1)[1]
    if not port.isdigit() or not 0 < int(port) < 65536:
        return "the port must be an integer in [1, 65535]"
    return None


def run_tasks(fn: Callable, tasks: Sequence, scheduler: str = SCHEDULER_LOCAL, workers: int = 1,
              progress: bool = True, desc: str = "") -> list:
    """``[fn(t) for t in tasks]``, computed on the scheduler; results in task order.

    Parameters
    ----------
    fn : callable
        A module-level function (workers import it by name).
    tasks : sequence
        One picklable argument per task.
    scheduler : str
        "local" or "tcp://HOST:PORT".
    workers : int
        Worker processes of the local cluster (1: in this process, no cluster).
    progress : bool
        A progress bar on a terminal (none elsewhere).
    """
    bar = tqdm(total=len(tasks), desc=desc, disable=None if progress else True, leave=False)
    try:
        if scheduler == SCHEDULER_LOCAL and workers <= 1:
            out = []
            for t in tasks:
                out.append(fn(t))
                bar.update()
            return out
        distributed = require("dask.distributed", f"a local cluster (--workers {workers})" if scheduler == SCHEDULER_LOCAL
                              else f"a Dask scheduler (--scheduler {scheduler})")
        Client, LocalCluster, as_completed = distributed.Client, distributed.LocalCluster, distributed.as_completed

        cluster = None
        if scheduler == SCHEDULER_LOCAL:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
        try:
            client = Client(cluster if cluster is not None else scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as e:
            if cluster is not None:
                cluster.close()
            raise SchedulerError(f"{scheduler}: cannot connect ({e})") from None
        try:
            futures = client.map(fn, list(tasks), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            out = [None] * len(futures)
            for future in as_completed(futures):
                out[index[future.key]] = future.result()
                bar.update()
            return out
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    finally:
        bar.close()
