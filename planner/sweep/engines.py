"""Where the points run: in this process, in a local pool of worker processes, or on a Dask
cluster. Every engine calls ``on_result`` once per point (in completion order) with the same
:class:`~planner.sweep.point.PointResult` the others would give; the order of the files is the
results writer's job.

A point that outlives ``point_timeout`` (s) or whose worker process dies is an "error" row and
the sweep goes on. The local pool enforces this by killing the worker and starting a fresh one:
a planner call (casadi, the re-timing) cannot be interrupted from inside.

The local pool runs any :class:`Task` (:func:`run_tasks`): a sweep's points here, the cells of
``check CELL... --workers N`` in :mod:`planner.sweep.batch`.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Protocol

from coordmotion.planner.sweep.grid import Point
from coordmotion.planner.sweep.point import PointResult, error_result, run_point

OnResult = Callable[[Any], None]


class Task(Protocol):
    """One unit of work for the pool; pickled to a worker process, so a module-level class."""

    index: int

    def run(self) -> Any:
        """The result, computed in the worker; must not raise for the task's own trouble."""

    def died(self, exit_code: int | None) -> Any:
        """The result, in this process, when the worker running it died."""

    def timed_out(self, seconds: float) -> Any:
        """The result, in this process, when it ran longer than ``seconds`` and was stopped."""


@dataclass(frozen=True)
class PointTask:
    """A sweep point as a pool task: its row, or an error row if it died or ran out of time."""

    point: Point

    @property
    def index(self) -> int:
        return self.point.index

    def run(self) -> PointResult:
        p = self.point
        return run_point(p.index, p.cell_data, p.cell_path, p.default_name)

    def died(self, exit_code: int | None) -> PointResult:
        return error_result(self.index, f"the worker process died running this point (exit code {exit_code})")

    def timed_out(self, seconds: float) -> PointResult:
        return error_result(self.index, timeout_message(seconds))


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def timeout_message(seconds: float) -> str:
    return f"the point took longer than --point-timeout {seconds:g} s and was stopped"


def run_serial(points: Iterable[Point], on_result: OnResult) -> None:
    """In this process, one after another (no timeout: nothing could stop a point)."""
    for p in points:
        on_result(run_point(p.index, p.cell_data, p.cell_path, p.default_name))


#: Seconds a new worker may take to start (the first one starts the forkserver, which imports
#: the planner and its solvers: seconds on a loaded machine).
WORKER_START_S = 300.0
_READY = "ready"


class PoolError(RuntimeError):
    """The pool's worker processes cannot start: nothing a point did, so no row can say it."""


def _serve(conn) -> None:
    """A pool worker: say it is ready, then run the tasks sent over ``conn`` until it sends None."""
    import signal

    # Ctrl-C reaches the whole process group: the sweep stops its workers itself, and a worker
    # must not die mid-point with a traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn.send(_READY)
    while True:
        try:
            p = conn.recv()
        except EOFError:
            return
        if p is None:
            return
        conn.send(p.run())


class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        # A worker that dies before it is ready failed to start (a script without the
        # ``if __name__ == "__main__":`` guard re-runs itself there): that is not a point's error.
        if not self.conn.poll(WORKER_START_S) or self._recv_ready() != _READY:
            self.proc.kill()
            self.proc.join()
            raise PoolError(f"a worker process could not start (exit code {self.proc.exitcode}); "
                            "a script that calls run_sweep or run_tasks must guard it with "
                            "if __name__ == \"__main__\": (Python multiprocessing)")
        self.point: Task | None = None
        self.deadline = float("inf")

    def _recv_ready(self):
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            return None

    def give(self, p: Task, timeout: float | None) -> None:
        self.point = p
        self.deadline = time.monotonic() + timeout if timeout else float("inf")
        self.conn.send(p)

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join()
        self.conn.close()


#: What the forkserver imports once for all workers: first the one-BLAS-thread setting (before
#: numpy), then the planner and the solvers its repair
#: stage imports lazily (casadi, scipy: about 2 s that each worker's first point would pay
#: again; toppra is not imported by the planner, only by the tests as a reference), then
#: planner.sweep.warm checks a tiny cell (first-call costs). The forkserver
#: skips a module that is missing, so this list cannot break a sweep.
WORKER_PRELOAD = ["coordmotion.planner.sweep.one_thread", "coordmotion.planner.sweep.point", "coordmotion.planner.pipeline", "coordmotion.planner.report", "coordmotion.planner.repair",
                  "coordmotion.planner.repair.retime", "coordmotion.planner.repair.replan", "coordmotion.planner.repair.jerk", "casadi",
                  "scipy.interpolate", "coordmotion.planner.sweep.warm"]


def _context():
    # forkserver: workers are forked from a clean single-threaded server that has the planner
    # imported once, so a worker (and its replacement after a timeout) starts in milliseconds and
    # never inherits the parent's threads (the progress bar, a Dask client).
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(WORKER_PRELOAD)
        return ctx
    return multiprocessing.get_context("spawn")


def run_pool(points: Iterable[Point], on_result: OnResult, workers: int,
             point_timeout: float | None = None) -> None:
    """A sweep's points on a local pool of ``workers`` processes, one point per worker at a time."""
    run_tasks([PointTask(p) for p in points], on_result, workers, point_timeout)


def run_tasks(tasks: Iterable[Task], on_result: OnResult, workers: int,
              timeout: float | None = None) -> None:
    """A local pool of ``workers`` processes, one task per worker at a time; ``on_result`` gets
    each task's result in completion order (in this process)."""
    todo = deque(tasks)
    if not todo:
        return
    ctx = _context()
    pool = [_Worker(ctx) for _ in range(max(1, min(workers, len(todo))))]
    try:
        while True:
            for w in pool:
                if w.point is None and todo:
                    w.give(todo.popleft(), timeout)
            busy = [w for w in pool if w.point is not None]
            if not busy:
                return
            wait_s = max(0.0, min(w.deadline for w in busy) - time.monotonic())
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy],
                             timeout=None if wait_s == float("inf") else wait_s))
            for i, w in enumerate(pool):
                if w.point is None:
                    continue
                result = _collect(w, ready, timeout)
                if result is None:
                    continue
                on_result(result)
                if w.proc.is_alive() and not w.conn.closed:
                    w.point = None
                else:
                    pool[i] = _Worker(ctx)
    finally:
        for w in pool:
            if w.point is not None:
                w.kill()
            else:
                w.stop()


def _collect(w: _Worker, ready: set, timeout: float | None):
    """The worker's result if it has one, the task's error if it died or ran out of time, else None."""
    task = w.point
    if w.conn in ready:
        try:
            return w.conn.recv()
        except (EOFError, OSError):
            pass  # it died while sending: fall through to the death below
    elif w.proc.sentinel not in ready:
        if time.monotonic() < w.deadline:
            return None
        w.kill()
        return task.timed_out(timeout)
    w.proc.join()
    code = w.proc.exitcode
    w.conn.close()
    return task.died(code)


def run_dask(points: Iterable[Point], on_result: OnResult, scheduler: str, workers: int,
             point_timeout: float | None = None) -> None:
    """The same points on a Dask distributed cluster: an existing scheduler at ``scheduler``
    (``tcp://host:8786``), or ``"local"`` for a LocalCluster of ``workers`` processes here.

    Only as many points are in flight as the cluster has threads, so a point's clock starts
    about when it starts running; a point out of time is given up (and its worker restarted
    where the cluster allows it, since the running call cannot be interrupted).
    """
    try:
        import dask
        from distributed import Client, LocalCluster
        from distributed import wait as dask_wait
    except ImportError:
        from coordmotion.planner.cell import CellError

        raise CellError("--scheduler: needs Dask distributed; install it with "
                        "pip install coordmotion[cluster]") from None
    todo = deque(points)
    if not todo:
        return
    # One death is one error row, as in the local pool; Dask's default would rerun the point on
    # three more workers and lose them too.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = None
        if scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, min(workers, len(todo))), threads_per_worker=1,
                                   processes=True, dashboard_address=None, silence_logs=40)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError, ValueError) as exc:
                from coordmotion.planner.cell import CellError

                raise CellError(f"--scheduler: cannot reach a Dask scheduler at {scheduler!r} ({exc})") from None
        try:
            _dask_loop(client, todo, on_result, point_timeout, dask_wait)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def _dask_loop(client, todo: deque, on_result: OnResult, point_timeout: float | None, dask_wait) -> None:
    slots = max(1, sum(client.nthreads().values()))
    running: dict = {}  # future -> (index, deadline)
    while todo or running:
        while todo and len(running) < slots:
            p = todo.popleft()
            fut = client.submit(run_point, p.index, p.cell_data, p.cell_path, p.default_name,
                                pure=False, key=f"coordmotion-point-{p.index}-{os.getpid()}-{time.time_ns()}")
            running[fut] = (p.index, time.monotonic() + point_timeout if point_timeout else float("inf"))
        next_deadline = min(d for _, d in running.values())
        wait_s = None if next_deadline == float("inf") else max(0.0, next_deadline - time.monotonic())
        try:
            done, _ = dask_wait(list(running), timeout=wait_s, return_when="FIRST_COMPLETED")
        except TimeoutError:  # the first deadline came before any result
            done = set()
        for fut in done:
            index, _ = running.pop(fut)
            if fut.status == "finished":
                on_result(fut.result())
            else:
                exc = fut.exception()
                on_result(error_result(index, f"the worker died or failed running this point ({type(exc).__name__})"))
        now = time.monotonic()
        for fut, (index, deadline) in list(running.items()):
            if fut not in done and now >= deadline:
                running.pop(fut)
                _give_up(client, fut)
                on_result(error_result(index, timeout_message(point_timeout)))


def _give_up(client, fut) -> None:
    """Cancel a point that ran out of time and restart the worker busy with it, if allowed."""
    busy = [w for w, keys in client.processing().items() if fut.key in keys]
    client.cancel(fut)
    if busy:
        try:
            client.restart_workers(busy, timeout=60)
        except Exception:  # a worker without a nanny cannot be restarted; it finishes the call
            pass
