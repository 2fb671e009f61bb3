"""Where independent tasks run: in this process, or on Dask (``dask.distributed``), a
local cluster of worker processes or an existing cluster at a scheduler's address.

``open_runner(workers, scheduler)`` gives a ``Runner``: ``submit(key, fn, *args)``
queues a task, ``next_done()`` waits for the next one to finish and gives its key and
``TaskResult``. A task's exception is its result's ``error`` (the reason, one line),
never the caller's, so one failing task stops no other; on Dask a task whose worker
dies is run again on another worker (Dask's ``allowed-failures``, 3 by default) and
only then recorded as failed. ``spikekal explore`` and ``spikekal reproduce --jobs``
both run their tasks through here.

With one worker and no scheduler the tasks run in this process, in the order they
were submitted, and Dask is not imported. A local cluster's workers ignore Ctrl-C
(``dask_setup``): it reaches the whole process group, and the client alone answers it.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from spikekal.errors import UserError


@dataclass(frozen=True)
class TaskResult:
    """What one task gave: its value, or the reason it failed (``user_error``: bad input,
    a ``UserError``'s message; otherwise a fault, named with its place); the seconds it
    ran."""

    value: Any = None
    error: str | None = None
    seconds: float = 0.0
    user_error: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None


def run_task(fn: Callable, *args) -> TaskResult:
    """Run ``fn(*args)``, timed; an exception becomes the result's one-line reason."""
    started = time.monotonic()
    try:
        value = fn(*args)
    except UserError as exc:
        return TaskResult(error=str(exc), seconds=time.monotonic() - started, user_error=True)
    except Exception as exc:        # any failure of one task is that task's result
        where = traceback.extract_tb(exc.__traceback__)[-1]
        place = f"{os.path.basename(where.filename)}:{where.lineno}"
        return TaskResult(error=f"{type(exc).__name__}: {exc} ({place})",
                          seconds=time.monotonic() - started)
    return TaskResult(value, None, time.monotonic() - started)


class SerialRunner:
    """Tasks in this process, one after another, in the order they were submitted."""

    workers = 1
    address = "in process"

    def __init__(self):
        self.queue: deque[tuple[str, Callable, tuple]] = deque()
        self.known: set[str] = set()

    def submit(self, key: str, fn: Callable, *args) -> None:
        if key not in self.known:
            self.known.add(key)
            self.queue.append((key, fn, args))

    @property
    def pending(self) -> int:
        return len(self.queue)

    def next_done(self) -> tuple[str, TaskResult]:
        key, fn, args = self.queue.popleft()
        return key, run_task(fn, *args)

    def close(self) -> None:
        self.queue.clear()


class DaskRunner:
    """Tasks on a Dask cluster: a ``LocalCluster`` of ``workers`` processes (one thread
    each), or the cluster whose scheduler is at ``scheduler``."""

    def __init__(self, workers: int | None, scheduler: str | None):
        try:
            from distributed import Client, LocalCluster, as_completed
        except ModuleNotFoundError:
            raise UserError("running on Dask needs dask.distributed: pip install "
                            "'dask[distributed]'") from None
        self.cluster = None
        if scheduler is None:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None,
                                        silence_logs=50,        # logging.CRITICAL
                                        preload=[__name__])     # dask_setup below
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout="20s")
            except (OSError, ValueError, TimeoutError) as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        info = self.client.scheduler_info()
        self.address = str(info.get("address", scheduler))
        self.workers = max(1, len(info.get("workers", {})))
        self.futures: dict[str, Any] = {}
        self.done_keys: set[str] = set()
        self.completed = as_completed()

    def submit(self, key: str, fn: Callable, *args) -> None:
        if key in self.futures or key in self.done_keys:
            return
        future = self.client.submit(run_task, fn, *args, key=key, pure=False)
        self.futures[key] = future
        self.completed.add(future)

    @property
    def pending(self) -> int:
        return len(self.futures)

    def next_done(self) -> tuple[str, TaskResult]:
        future = next(self.completed)
        key = str(future.key)
        self.futures.pop(key, None)
        self.done_keys.add(key)
        try:
            result = future.result()
        except Exception as exc:    # a worker that died too often, a lost task
            result = TaskResult(error=f"{type(exc).__name__}: {exc}")
        future.release()
        return key, result

    def close(self) -> None:
        for future in self.futures.values():
            future.cancel()
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each local worker process as it starts: the worker
    ignores SIGINT. A terminal's Ctrl-C reaches every process of the group; the client
    answers it (the command says "interrupted" and closes the cluster, which stops the
    workers), and a worker that took it too would print its own traceback and die."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


Runner = SerialRunner | DaskRunner


@contextlib.contextmanager
def open_runner(workers: int | None = None, scheduler: str | None = None,
                flag: str = "--workers") -> Iterator[Runner]:
    """The runner for ``workers`` local worker processes (None: one per core) or the
    Dask cluster at ``scheduler`` (``tcp://HOST:PORT``), closed on leaving the block; one
    local worker runs in this process. ``flag`` names ``workers`` in errors."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise UserError(f"{flag} must be at least 1, got {workers!r}")
    if scheduler is not None and workers is not None:
        raise UserError(f"{flag} is for a local cluster; an existing cluster (--scheduler) "
                        "has its own workers")
    workers = workers if workers is not None else (os.cpu_count() or 1)
    runner: Runner = (SerialRunner() if scheduler is None and workers == 1
                      else DaskRunner(workers if scheduler is None else None, scheduler))
    try:
        yield runner
    finally:
        runner.close()


def run_all(runner: Runner, fn: Callable, tasks: Iterable) -> Iterator[tuple[Any, TaskResult]]:
    """``fn(task)`` for every task on ``runner``; yields ``(task, result)`` as each
    finishes."""
    by_key = {}
    for task in tasks:
        key = f"{getattr(fn, '__name__', 'task')}-{uuid.uuid4().hex}"
        by_key[key] = task
        runner.submit(key, fn, task)
    while by_key:
        key, result = runner.next_done()
        yield by_key.pop(key), result
