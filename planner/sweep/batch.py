"""``check CELL [CELL ...] --workers N``: the cells of one batch checked on the sweep's local pool.

Each cell file is read and validated here, in the order given (an invalid one is an error entry,
as in the in-process check); the valid cells are planned in worker processes
(:func:`planner.sweep.engines.run_tasks`) and their plans come back whole, so the reports are
written from the same Plan by the same code as in-process, in the order of the arguments.

A worker process that dies (killed, out of memory) makes its cell an error entry whose message
says so; a planner exception in a worker is raised again here, with the worker's traceback as
its cause, as it would have been raised in-process.
"""

from __future__ import annotations

import pickle
import sys
import time
import traceback
from dataclasses import dataclass
from typing import Callable

from coordmotion.planner import pipeline  # pipeline.plan looked up at each call: a test may replace it
from coordmotion.planner.cell import CellError, load_cell, shown_path
from coordmotion.planner.report import CheckedCell

#: The JUnit error type (CheckedCell.error_type) of a cell whose worker process died.
WORKER_DIED = "worker died"
#: What ``--workers`` accepts: one process (in-process) up to a pool far larger than any machine
#: this is run on needs; a bigger number is more likely a typo than a wish.
MOST_WORKERS = 64


def parse_workers(text: str) -> int:
    """``--workers N`` as a whole number 1..MOST_WORKERS, else a CellError naming the option."""
    try:
        n = int(text.strip())
    except ValueError:
        n = None
    if n is None or not 1 <= n <= MOST_WORKERS:
        raise CellError(f"--workers: expected a whole number of worker processes from 1 to {MOST_WORKERS}, "
                        f"got {text!r}")
    return n


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker process, as the cause of its copy here."""

    def __str__(self) -> str:
        return self.args[0]


@dataclass(frozen=True)
class CellDone:
    """What a worker sends back for one cell: its plan and the seconds planning took, or the
    exception the planner raised (with its traceback text)."""

    index: int
    plan: object | None = None  # planner.types.Plan
    seconds: float = 0.0
    exception: BaseException | None = None
    traceback: str = ""
    died: str = ""  # the message when the worker died; set in this process


@dataclass(frozen=True)
class CellTask:
    """One valid cell of the batch, for the pool."""

    index: int
    path: str
    cell: object  # planner.cell.Cell
    repair: bool
    progress: bool  # the planner's progress lines on the worker's stderr

    def run(self) -> CellDone:
        started = time.perf_counter()
        try:
            p = pipeline.plan(self.cell, repair=self.repair, progress=_stderr_line if self.progress else None)
        except Exception as exc:  # raised again in the batch's process
            return CellDone(self.index, exception=_picklable(exc), traceback=traceback.format_exc())
        return CellDone(self.index, p, time.perf_counter() - started)

    def died(self, exit_code: int | None) -> CellDone:
        how = f"killed by signal {-exit_code}" if exit_code is not None and exit_code < 0 else f"exit code {exit_code}"
        return CellDone(self.index, died=f"{shown_path(self.path)}: the worker process checking this cell died "
                                         f"({how}), so it has no verdict; check it again")

    def timed_out(self, seconds: float) -> CellDone:  # check sets no timeout: never called
        return CellDone(self.index, died=f"{shown_path(self.path)}: stopped after {seconds:g} s")


def _stderr_line(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _picklable(exc: Exception) -> Exception:
    """``exc`` itself when it survives the trip back, else a RuntimeError with its type and text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def check_batch(paths: list[str], *, repair: bool, workers: int, progress: Callable[[str], None] | None,
                clock: Callable[[], float]) -> list[CheckedCell]:
    """Every cell file checked, in the order given (a cell whose worker died: an error case of
    type WORKER_DIED). ``workers`` 1, or a single file: in this process, one after another; else a pool of at
    most ``workers`` processes. ``clock``: the wall clock a case is timed with (in the pool:
    reading and validating here, plus the worker's own clock around the planning)."""
    if workers <= 1 or len(paths) < 2:
        return [_in_process(path, repair, progress, clock) for path in paths]
    loaded: list[tuple[str, float, object | None, str | None]] = []
    for path in paths:
        started = clock()
        try:
            cell, error = load_cell(path), None
        except CellError as exc:
            cell, error = None, str(exc)
        loaded.append((path, clock() - started, cell, error))
    tasks = [CellTask(i, path, cell, repair, progress is not None)
             for i, (path, _, cell, _) in enumerate(loaded) if cell is not None]
    done: dict[int, CellDone] = {}

    def on_result(result: CellDone) -> None:
        if result.exception is not None:
            raise result.exception from RemoteTraceback(f"\n(in the worker process)\n{result.traceback}")
        done[result.index] = result

    from coordmotion.planner.sweep.engines import run_tasks  # the pool's machinery only where it is used

    run_tasks(tasks, on_result, workers)
    cases = []
    for i, (path, seconds, cell, error) in enumerate(loaded):
        if cell is None:
            cases.append(CheckedCell(path, seconds, error=error))
        elif done[i].died:
            cases.append(CheckedCell(path, seconds, error=done[i].died, error_type=WORKER_DIED))
        else:
            cases.append(CheckedCell(path, seconds + done[i].seconds, plan=done[i].plan))
    return cases


def _in_process(path: str, repair: bool, progress, clock) -> CheckedCell:
    """One cell read, validated and planned here, timed as one span of ``clock``."""
    started = clock()
    try:
        cell = load_cell(path)
    except CellError as exc:
        return CheckedCell(path, clock() - started, error=str(exc))
    p = pipeline.plan(cell, repair=repair, progress=progress)
    return CheckedCell(path, clock() - started, plan=p)
