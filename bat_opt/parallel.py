"""Independent tasks (throws, problems, parameter combinations) on a Dask scheduler.

:func:`run_tasks` maps a function over tasks and returns the results in task order, whatever
the order in which they complete: ``scheduler="local"`` with one worker runs them in this process
(no cluster: debuggable, and the default for single runs); with N > 1 workers it starts an
embedded ``dask.distributed.LocalCluster`` of N single-threaded worker processes for the call;
an address ``tcp://HOST:PORT`` uses an existing scheduler and its workers (which need bat_opt
installed). Each task must carry its own seed, so that the results do not depend on the number
of workers or on which worker ran what. Work that a process caches (the NLP solvers, built once
per structure) is built once per worker process and reused by its later tasks.

Ctrl-C (SIGINT) during a run raises :class:`Interrupted`, a KeyboardInterrupt that carries the
results of the tasks that finished; the tasks not yet run are cancelled and the local cluster is
shut down before it is raised. The local cluster's worker processes ignore SIGINT (a terminal
sends Ctrl-C to the whole process group): this process stops them, so that they do not each die
with a traceback of their own.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import signal
import sys
import threading
import time
from typing import Callable, Sequence

from tqdm import tqdm

from bat_opt.errors import BatOptError
from bat_opt.extras import require

SCHEDULER_LOCAL = "local"
#: how long a connection to a scheduler address may take [s]
CONNECT_TIMEOUT = 10.0
#: the largest local cluster
MAX_WORKERS = 64
#: ``progress`` of :func:`run_tasks` that shows progress also where standard error is not a
#: terminal (a log): a plain line every :data:`PROGRESS_INTERVAL` seconds and one at the end
PROGRESS_ALWAYS = "always"
#: how often a plain progress line is written [s]
PROGRESS_INTERVAL = 5.0
#: the loggers of the cluster's machinery, silenced while it shuts down (a heartbeat or a comm
#: closing under it logs a traceback of no use to the user)
CLUSTER_LOGGERS = ("distributed", "tornado", "asyncio")


class SchedulerError(BatOptError, RuntimeError):
    """The scheduler could not be reached or started; the message says which and why."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped :func:`run_tasks`. ``results`` lists the results in task order, None where
    a task did not finish; ``finished`` says which did (a task may return None)."""

    def __init__(self, results: list, finished: list[bool]):
        super().__init__(f"interrupted: {sum(finished)} of {len(finished)} tasks finished")
        self.results, self.finished = results, finished

    @property
    def done(self) -> int:
        """How many tasks finished."""
        return sum(self.finished)

    @property
    def total(self) -> int:
        """How many tasks the run had."""
        return len(self.finished)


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


class Progress:
    """A tqdm bar on a terminal (``progress`` True or :data:`PROGRESS_ALWAYS`); without a terminal,
    nothing, or with :data:`PROGRESS_ALWAYS` a plain line every :data:`PROGRESS_INTERVAL` seconds
    and one at the end (a log has no use for a carriage-return bar)."""

    def __init__(self, total: int, desc: str, progress):
        self.total, self.desc, self.n = total, desc or "tasks", 0
        terminal = sys.stderr is not None and sys.stderr.isatty()
        self.lines = progress == PROGRESS_ALWAYS and not terminal and sys.stderr is not None
        self.bar = None
        if progress and terminal and not self.lines:
            self.bar = tqdm(total=total, desc=desc, leave=False)
        self.t0 = self.last = time.monotonic()

    def update(self) -> None:
        self.n += 1
        if self.bar is not None:
            self.bar.update()
        elif self.lines and self.n < self.total and time.monotonic() - self.last >= PROGRESS_INTERVAL:
            self._line()

    def _line(self, interrupted: bool = False) -> None:
        self.last = time.monotonic()
        t = self.last - self.t0
        if interrupted:
            end = " (interrupted)"
        else:   # the rest at the mean rate so far
            end = f", about {t * (self.total - self.n) / self.n:.0f} s left" if 0 < self.n < self.total else ""
        print(f"progress  {self.desc}: {self.n}/{self.total} done after {t:.0f} s{end}", file=sys.stderr, flush=True)

    def close(self, interrupted: bool = False) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.lines:
            self._line(interrupted)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored, in this process and in the processes it starts meanwhile (they inherit an
    ignored signal, and Python leaves it ignored). A no-op outside the main thread, which alone
    may set signal handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:   # (None: a handler set outside Python, which cannot be put back; the default then)
        signal.signal(signal.SIGINT, old if old is not None else signal.SIG_DFL)


@contextlib.contextmanager
def _quiet(loggers=CLUSTER_LOGGERS):
    """The cluster's loggers silenced (in this process) for the block."""
    old = {name: logging.getLogger(name).level for name in loggers}
    for name in loggers:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for name, level in old.items():
            logging.getLogger(name).setLevel(level)


def run_tasks(fn: Callable, tasks: Sequence, scheduler: str = SCHEDULER_LOCAL, workers: int = 1,
              progress: bool | str = True, desc: str = "") -> list:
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
    progress : bool or "always"
        True: a progress bar on a terminal, none elsewhere; :data:`PROGRESS_ALWAYS`: also where
        standard error is not a terminal, as plain lines; False: none.
    desc : str
        What the progress shows the tasks as.

    Raises
    ------
    Interrupted
        On Ctrl-C, once the unfinished tasks are cancelled and the local cluster is shut down,
        with the results of the tasks that finished.
    """
    with task_pool(scheduler, workers) as run:
        return run(fn, tasks, progress, desc)


@contextlib.contextmanager
def task_pool(scheduler: str = SCHEDULER_LOCAL, workers: int = 1):
    """One scheduler for several rounds of tasks: yields ``run(fn, tasks, progress=True, desc="")``,
    which is :func:`run_tasks` on the pool's cluster (started once, shut down on leaving), for a
    computation whose later tasks depend on earlier results (the closed loop's learning runs its
    throws in order, each batch with what the throws before it taught)."""
    if scheduler == SCHEDULER_LOCAL and workers <= 1:
        yield functools.partial(_run_rounds, None)
        return
    distributed = require("dask.distributed", f"a local cluster (--workers {workers})" if scheduler == SCHEDULER_LOCAL
                          else f"a Dask scheduler (--scheduler {scheduler})")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    cluster = client = None
    try:
        if scheduler == SCHEDULER_LOCAL:
            # the workers are started with SIGINT ignored (see the module docstring); silence_logs
            # also holds for them: an error of a task reaches this process through its future
            with _sigint_ignored():
                # no dashboard; the scheduler's HTTP server (which it starts anyway) on a free port
                # of localhost, not on 8787, where another cluster would make it warn
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                       silence_logs=logging.CRITICAL)
        try:
            client = Client(cluster if cluster is not None else scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as e:
            raise SchedulerError(f"{scheduler}: cannot connect ({e})") from None
        yield functools.partial(_run_rounds, (client, distributed.as_completed))
    finally:
        # client before cluster, quietly and not to be interrupted half-way (every step has its timeout)
        with _sigint_ignored(), _quiet():
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close()
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close()


def _run_rounds(pool, fn: Callable, tasks: Sequence, progress: bool | str = True, desc: str = "") -> list:
    """One round of :func:`task_pool`: in this process (``pool`` None) or on its client."""
    n = len(tasks)
    bar = Progress(n, desc, progress)
    out, finished = [None] * n, [False] * n
    interrupted = False
    try:
        if pool is None:
            for i, t in enumerate(tasks):
                out[i] = fn(t)
                finished[i] = True
                bar.update()
            return out
        return _run_on_client(*pool, fn, tasks, out, finished, bar)
    except KeyboardInterrupt:
        interrupted = True
        raise Interrupted(out, finished) from None
    finally:
        bar.close(interrupted)


def _run_on_client(client, as_completed, fn, tasks, out, finished, bar) -> list:
    """:func:`run_tasks` on a Dask client, filling ``out`` and ``finished`` as the tasks complete;
    the unfinished tasks are cancelled when it does not complete (on a shared scheduler they would
    run on)."""
    futures = client.map(fn, list(tasks), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for future in as_completed(futures):
            i = index[future.key]
            out[i] = future.result()
            finished[i] = True
            bar.update()
    except KeyboardInterrupt:
        # the tasks that finished between the last result taken and the Ctrl-C count too
        with _sigint_ignored():
            for i, f in enumerate(futures):
                if not finished[i] and f.status == "finished":
                    with contextlib.suppress(Exception):
                        out[i] = f.result(timeout=CONNECT_TIMEOUT)
                        finished[i] = True
        raise
    finally:
        if not all(finished):
            with _sigint_ignored(), _quiet(), contextlib.suppress(Exception):
                client.cancel(futures)
    return out
