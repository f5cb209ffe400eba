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

import math
import multiprocessing
import os
import socket
import struct
import time
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Protocol

from coordmotion.planner.cell import CellError
from coordmotion.planner.sweep.grid import Point
from coordmotion.planner.sweep.point import NOT_ENOUGH_MEMORY, PointResult, error_result, memory_reason, run_point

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
        limit = address_space_limit()
        hint = (f"; under this address-space limit ({limit / 2**20:.0f} MB a process) most likely "
                f"{NOT_ENOUGH_MEMORY}" if limit is not None else "")
        return error_result(self.index, f"the worker process died running this point (exit code {exit_code}){hint}")

    def timed_out(self, seconds: float) -> PointResult:
        return error_result(self.index, timeout_message(seconds))


#: What ``--workers`` accepts: one process (in-process) up to a pool far larger than any machine
#: this is run on needs; a bigger number is more likely a typo than a wish.
MOST_WORKERS = 64


def parse_workers(text: str, least: int = 1) -> int:
    """``--workers N`` as a whole number least..MOST_WORKERS, else a CellError naming the option
    (``check``: 1 and up; ``sweep``: 0, in this process, and up)."""
    try:
        n = int(text.strip())
    except ValueError:
        n = None
    if n is None or not least <= n <= MOST_WORKERS:
        raise CellError(f"--workers: expected a whole number {_workers_range(least)}, got {text!r}")
    return n


def check_workers(n: int, least: int = 1) -> int:
    """A number of workers given as a number (run_sweep's ``workers``): the same rule."""
    if isinstance(n, bool) or not isinstance(n, int) or not least <= n <= MOST_WORKERS:
        raise CellError(f"--workers: expected a whole number {_workers_range(least)}, got {n!r}")
    return n


def _workers_range(least: int) -> str:
    zero = " (0: in this process)" if least == 0 else ""
    return f"of worker processes from {least}{zero} to {MOST_WORKERS}"


def default_workers() -> int:
    """All cores this process may use, at most MOST_WORKERS (the cap of ``--workers``)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MOST_WORKERS))


def address_space_limit() -> int | None:
    """RLIMIT_AS of this process (``ulimit -v``) in bytes, or None without one."""
    try:
        import resource

        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError):
        return None
    return None if limit == resource.RLIM_INFINITY or limit < 0 else int(limit)


#: Address space a process of the sweep needs under ``ulimit -v`` (bytes): measured, a pool
#: worker holds 251 MB after its imports and about 480 MB (virtual) after a point of the paper
#: cell without a limit; under limits a 24-point sweep of it ran with 390 MB a process (all go)
#: and not with 244 MB (every point a MemoryError) or 293 MB (the pool ran, the map's OpenBLAS
#: buffer could not be had and OpenBLAS ended the process). Below this the sweep is refused,
#: before any work, rather than lose its points or its summary.
SWEEP_PROCESS_BYTES = 320 * 2**20


def check_memory() -> None:
    """Raise CellError "not enough memory" when a process of the sweep cannot have the address
    space it needs (SWEEP_PROCESS_BYTES under ``ulimit -v``), and load what the final files need
    (matplotlib, pyarrow, the BLAS buffer) now, so that a want of memory there is an exit 2
    before the folder is made, not a process that OpenBLAS ends after the points are done."""
    limit = address_space_limit()
    if limit is not None and limit < SWEEP_PROCESS_BYTES:
        raise CellError(f"{NOT_ENOUGH_MEMORY} for a sweep ({SWEEP_PROCESS_BYTES / 2**20:.0f} MB of address "
                        f"space a process needed, {limit / 2**20:.0f} MB allowed by ulimit -v)")
    try:
        import numpy as np

        np.ones((64, 64)) @ np.ones((64, 64))  # OpenBLAS's buffer, taken while there is room
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401
        try:
            import pyarrow.parquet  # noqa: F401
        except ImportError as exc:
            if memory_reason(exc):
                raise
    except (MemoryError, ImportError, OSError) as exc:
        reason = memory_reason(exc)
        if not reason:
            raise
        available = "" if limit is None else f", {limit / 2**20:.0f} MB allowed by ulimit -v"
        raise CellError(f"{NOT_ENOUGH_MEMORY} for a sweep: the libraries of its map and results "
                        f"could not be loaded ({type(exc).__name__}{available})") from None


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


#: Seconds ``--scheduler ADDRESS`` may take to answer by default (``--connect-timeout``).
CONNECT_TIMEOUT_S = 10.0
#: The longest ``--connect-timeout`` accepted: an hour; more is a typo, not a slow network.
MOST_CONNECT_TIMEOUT_S = 3600.0
DASK_DEFAULT_PORT = 8786
#: Largest first message a Dask server sends on a new connection (its handshake: a few dozen
#: bytes of msgpack); a larger length is not a Dask handshake.
_MOST_HANDSHAKE_BYTES = 64 * 1024


def check_connect_timeout(seconds: float) -> float:
    """``--connect-timeout S`` as a number of seconds, else a CellError naming the option."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= MOST_CONNECT_TIMEOUT_S):
        raise CellError(f"--connect-timeout: expected seconds above 0 and at most {MOST_CONNECT_TIMEOUT_S:g}, "
                        f"got {seconds!r}")
    return float(seconds)


def check_engine(scheduler: str | None, connect_timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise CellError when the engine cannot run: not enough memory (:func:`check_memory`),
    or, naming ``--scheduler`` and the address, Dask not installed, or an address where no Dask scheduler answers within ``connect_timeout`` s
    (nothing listens, a server that says nothing, a server of another kind). Called before the
    output folder is made; the local pool and ``"local"`` need no check here.

    A Dask scheduler sends its handshake first, unasked, on every new connection (8 bytes of
    message length, the frame count and lengths, then msgpack): the probe reads that much and
    no more, so a silent or foreign server ends in the time given, not in Dask's own retries.
    """
    if scheduler is not None and scheduler != "local":
        connect_timeout = check_connect_timeout(connect_timeout)  # a typo costs no import
    check_memory()
    if scheduler is None:
        return
    try:  # the cluster extra: optional
        from distributed.comm import parse_address
        from distributed.comm.addressing import parse_host_port
    except ImportError:
        raise CellError("--scheduler: needs Dask distributed; install it with "
                        "pip install coordmotion[cluster]") from None
    if scheduler == "local":
        return

    try:
        scheme, where = parse_address(scheduler)
        host, port = parse_host_port(where, default_port=DASK_DEFAULT_PORT)
    except (ValueError, TypeError) as exc:
        raise CellError(f"--scheduler: {scheduler!r} is not an address; expected tcp://HOST:PORT, "
                        f"HOST:PORT or local ({exc})") from None
    if scheme not in ("tcp", "tls"):
        return  # another transport (ucx, inproc): Dask's own connect, with --connect-timeout
    problem = _probe(host, port, connect_timeout, handshake=scheme == "tcp")
    if problem:
        raise CellError(f"--scheduler: no Dask scheduler at {scheduler!r}: {problem}")


def _probe(host: str, port: int, timeout: float, handshake: bool) -> str:
    """Why no Dask scheduler answers at host:port within ``timeout`` s, or "" when one does."""
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.timeout:
        return f"no answer to a connection within --connect-timeout {timeout:g} s"
    except OSError as exc:
        return f"cannot connect ({exc.strerror or exc})"
    with sock:
        if not handshake:
            return ""
        try:
            head = _read_exactly(sock, 8, deadline)
            if head is None:
                return "the server closed the connection without a word: it is not a Dask scheduler"
            (length,) = struct.unpack("<Q", head)
            if not 8 <= length <= _MOST_HANDSHAKE_BYTES:
                return f"it answered, but not as a Dask scheduler does (it sent {head[:8]!r})"
            body = _read_exactly(sock, length, deadline)
        except socket.timeout:
            return (f"it accepted the connection but sent no Dask handshake within --connect-timeout "
                    f"{timeout:g} s: it is not a Dask scheduler, or it is too busy to answer")
        except OSError as exc:
            return f"the connection failed ({exc.strerror or exc})"
    if body is None or b"pickle-protocol" not in body:
        return "it answered, but not as a Dask scheduler does (no Dask handshake)"
    return ""


def _read_exactly(sock: socket.socket, n: int, deadline: float) -> bytes | None:
    """``n`` bytes from ``sock`` before ``deadline`` (socket.timeout after it), None at EOF."""
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise socket.timeout
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


def run_dask(points: Iterable[Point], on_result: OnResult, scheduler: str, workers: int,
             point_timeout: float | None = None, connect_timeout: float = CONNECT_TIMEOUT_S) -> None:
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
                client = Client(scheduler, timeout=connect_timeout)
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
