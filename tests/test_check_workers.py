"""``check CELL... --workers N``: the cells checked on the sweep's pool give the same stdout,
--json and --junit as in this process; bad --workers values; a worker that dies.

The batch: the paper's Table 2 first (go after repair, the slowest of the four, so in the pool
the others finish before it and only the writer puts it back in front), joint_out_of_range
(no-go), gain_boolean (invalid) and slow_pair (go on the raw generator).
"""

from __future__ import annotations

import io
import json
import re
import signal
import threading
import time
from contextlib import redirect_stderr, redirect_stdout

import pytest

from coordmotion import cli
from coordmotion.planner.cell import load_cell
from coordmotion.planner.sweep.batch import WORKER_DIED, CellTask, parse_workers
from coordmotion.planner.sweep.engines import run_tasks
from tests.helpers import FIXTURES, PAPER_CELL, tiny_cell_text

GOOD, BAD = FIXTURES / "good", FIXTURES / "bad"
BATCH = [PAPER_CELL, GOOD / "joint_out_of_range.toml", BAD / "gain_boolean.toml", GOOD / "slow_pair.toml"]
TIME_ATTR = re.compile(r' time="([0-9.]+)"')


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """For --workers 1 and 2: (exit, stdout, stderr) of the text report, and of --json with
    --junit, and the JUnit text."""
    folder = tmp_path_factory.mktemp("workers")
    cells = [str(p) for p in BATCH]
    got = {}
    for n in ("1", "2"):
        junit = folder / f"cells-{n}.xml"
        text = run_cli(["check", *cells, "--quiet", "--workers", n])
        as_json = run_cli(["check", *cells, "--quiet", "--workers", n, "--json", "--junit", str(junit)])
        got[n] = (text, as_json, junit.read_text(encoding="utf-8"))
    return got


def test_the_pool_prints_the_same_text_report_as_in_process(outputs):
    (code1, out1, err1), _, _ = outputs["1"]
    (code2, out2, err2), _, _ = outputs["2"]
    assert code1 == code2 == cli.EXIT_INPUT  # the worst of the batch: an invalid cell
    assert out2 == out1 and err2 == err1
    # in the order of the arguments, the invalid cell left out of the text and named on stderr
    heads = [line for line in out1.splitlines() if line.startswith(("GO  ", "NO-GO  "))]
    assert [h.split()[:2] for h in heads] == [["GO", "paper-table2"], ["NO-GO", "joint-out-of-range"],
                                              ["GO", "slow-pair"]]
    assert err1.startswith("error: ") and "gain_boolean.toml: robots.B.gain" in err1


def test_the_pool_prints_the_same_json_as_in_process(outputs):
    _, (code1, out1, _), _ = outputs["1"]
    _, (code2, out2, _), _ = outputs["2"]
    assert code1 == code2 == cli.EXIT_INPUT
    assert out2 == out1
    assert [d["verdict"] for d in json.loads(out1)] == ["go", "no-go", "error", "go"]


def test_the_pool_writes_the_same_junit_but_for_the_wall_times(outputs):
    junit1, junit2 = outputs["1"][2], outputs["2"][2]
    assert TIME_ATTR.sub("", junit2) == TIME_ATTR.sub("", junit1)
    # the times are this run's own: each case's is positive but the invalid one's (read only),
    # and the suite's is their sum (each written to 1 ms)
    times = [float(t) for t in TIME_ATTR.findall(junit2)]
    suite, cases = times[0], times[2:]
    assert len(cases) == 4 and all(t > 0 for k, t in enumerate(cases) if k != 2)
    assert suite == pytest.approx(sum(cases), abs=0.003)
    assert '<error type="input error"' in junit2


@pytest.mark.parametrize("value", ["0", "65", "two", "2.5", "", "-1"])
def test_a_bad_workers_value_is_an_input_error_before_any_work(value, tmp_path):
    junit = tmp_path / "cells.xml"
    code, out, err = run_cli(["check", str(GOOD / "slow_pair.toml"), "--workers", value, "--junit", str(junit)])
    assert code == cli.EXIT_INPUT
    assert out == ""
    assert err == f"error: --workers: expected a whole number of worker processes from 1 to 64, got {value!r}\n"
    assert not junit.exists()


def test_workers_accepts_1_to_64():
    assert [parse_workers(v) for v in ("1", "2", " 8 ", "64")] == [1, 2, 8, 64]


# 0.1 mm/s for a 30 mm move: the generator runs for max_duration (minutes of samples), so the
# worker is still planning it when it is killed.
SLOW_CELL = tiny_cell_text(dt=0.001, speed=0.1, max_duration=300.0)


def test_a_worker_that_dies_makes_its_cell_an_error_and_the_batch_goes_on(tmp_path):
    psutil = pytest.importorskip("psutil")
    slow = tmp_path / "never_ends.toml"
    slow.write_text(SLOW_CELL, encoding="utf-8")
    junit = tmp_path / "cells.xml"
    me = psutil.Process()
    killed = []

    def kill_the_worker():  # one valid cell: one pool worker, a child of the forkserver, our child
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            workers = [g for c in me.children() for g in c.children()]
            if workers:
                time.sleep(0.3)  # planning by now
                workers[0].send_signal(signal.SIGKILL)
                killed.append(workers[0].pid)
            time.sleep(0.05)

    killer = threading.Thread(target=kill_the_worker)
    killer.start()
    code, out, err = run_cli(["check", str(slow), str(BAD / "gain_boolean.toml"), "--workers", "2",
                              "--quiet", "--json", "--junit", str(junit)])
    killer.join()
    assert killed
    assert code == cli.EXIT_BUG  # no verdict for a cell, and not the input's fault
    dead, invalid = json.loads(out)
    assert dead["verdict"] == invalid["verdict"] == "error"
    assert dead["file"].endswith("never_ends.toml") and dead["cell"] == "never_ends"
    assert "the worker process checking this cell died (killed by signal 9)" in dead["reasons"][0]
    assert "robots.B.gain" in invalid["reasons"][0]
    assert err.count("error: ") == 2
    xml = junit.read_text(encoding="utf-8")
    assert xml.count(f'<error type="{WORKER_DIED}"') == 1 and xml.count('<error type="input error"') == 1


def test_a_planner_exception_in_a_worker_comes_back_with_its_traceback():
    """A planner bug is not a dead worker: the task returns the exception (raised again by the
    batch, exit 3 as in-process) with the worker's traceback."""
    cell = load_cell(GOOD / "slow_pair.toml")
    tasks = [CellTask(0, "broken.toml", None, True, False), CellTask(1, "slow_pair.toml", cell, False, False)]
    got = {}
    run_tasks(tasks, lambda r: got.setdefault(r.index, r), workers=2)
    assert isinstance(got[0].exception, AttributeError) and got[0].plan is None
    assert "Traceback" in got[0].traceback and "pipeline.py" in got[0].traceback
    assert got[1].exception is None and got[1].plan.go and got[1].seconds > 0


def test_a_planner_exception_from_a_worker_is_exit_3_with_the_workers_traceback(monkeypatch):
    """What the batch does with a worker's exception (the pool replaced by one that hands back
    the task's own result, as the real one does above): one line and exit 3 as in-process, and
    --traceback shows the worker's traceback."""
    import coordmotion.planner.pipeline
    from coordmotion.planner.sweep import engines

    def pool_of_this_process(tasks, on_result, workers, timeout=None):
        for task in tasks:  # CellTask.run here: the broken planner raises, run returns it
            on_result(task.run())

    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(engines, "run_tasks", pool_of_this_process)
    monkeypatch.setattr(coordmotion.planner.pipeline, "plan", broken)
    argv = ["check", str(GOOD / "slow_pair.toml"), str(BAD / "gain_boolean.toml"), "--workers", "2", "--quiet"]
    code, out, err = run_cli(argv)
    assert code == cli.EXIT_BUG and out == ""
    assert err.count("\n") == 1 and "internal error (RuntimeError: a bug)" in err
    code, out, err = run_cli(argv + ["--traceback"])
    assert code == cli.EXIT_BUG and out == ""
    assert "(in the worker process)" in err and "RuntimeError: a bug" in err and "broken" in err
