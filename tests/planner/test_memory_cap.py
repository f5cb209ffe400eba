"""The sample cap follows the memory a process may take: under an address-space limit, a valid
cell whose run would not fit is exit 2 at validation, a cell that fits still runs, and the
estimate the check uses is not below the peak a run really reaches.

The limit is a real one: the CLI runs in a subprocess with RLIMIT_AS set in preexec_fn (what
``ulimit -v`` sets), so the numbers the validation reads are the kernel's, not a test's.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time

import pytest

from coordmotion.planner.cell import BYTES_PER_ROW_HELD
from tests.helpers import PAPER_CELL, ROOT

#: The address-space limit of the limited runs: room for the interpreter, numpy and the paper
#: cell's plan (about 200 MB of address space), not for a long cell.
LIMIT_BYTES = 768 * 2**20


def _cell(tmp_path, name: str, sample_time: float, max_duration: float, slow_down: float = 1.0):
    """The paper cell at another period and max_duration, both speeds divided by slow_down."""
    text = PAPER_CELL.read_text(encoding="utf-8")
    text = text.replace("sample_time = 0.001", f"sample_time = {sample_time!r}")
    text = text.replace("max_duration = 600.0", f"max_duration = {max_duration!r}")
    assert f"sample_time = {sample_time!r}" in text and f"max_duration = {max_duration!r}" in text
    if slow_down != 1.0:
        for speed in ("speed = 10.0", "speed = 200.0"):
            assert speed in text
            text = text.replace(speed, f"speed = {float(speed.split('= ')[1]) / slow_down!r}")
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _limited(limit_bytes: int):
    def set_limit():
        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))
    return set_limit


#: One BLAS thread in the limited runs: a BLAS library sized for a many-core machine reserves
#: address space per thread at import, which would count against the limit before any cell is read.
_ONE_THREAD = {name: "1" for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}


def _check(path, limit_bytes: int | None):
    started = time.monotonic()
    done = subprocess.run([sys.executable, "cli.py", "check", "--quiet", str(path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env={**os.environ, **_ONE_THREAD},
                          preexec_fn=None if limit_bytes is None else _limited(limit_bytes))
    return done, time.monotonic() - started


def test_speeds_in_the_paper_cell_are_what_the_cell_builder_replaces():
    text = PAPER_CELL.read_text(encoding="utf-8")
    assert text.count("speed = 10.0") == 1 and text.count("speed = 200.0") == 1


@pytest.mark.slow
def test_a_cell_that_would_not_fit_is_exit_2_at_validation(tmp_path):
    # 0.1 ms and speeds / 4: a motion of about 93 s (4 x the paper's 23.3 s), about 0.95 M raw
    # rows and as many program rows at BYTES_PER_ROW_HELD each: some 650 MB, more than half of
    # what the 768 MB limit leaves
    big = _cell(tmp_path, "big", 1e-4, 100.0, slow_down=4.0)
    done, seconds = _check(big, LIMIT_BYTES)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stdout == ""  # no partial report
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert str(big) in message and ": max_duration: the cell asks for " in message
    assert "sample_time 0.0001 s" in message and "max_duration 100 s" in message
    raw = int(message.split("the cell asks for ")[1].split(" raw rows")[0].replace(",", ""))
    program = int(message.split(" program rows")[0].rsplit(" ", 1)[1].replace(",", ""))
    assert 0.9e6 < raw < 1.0e6 and 0.9e6 < program <= 1_000_001  # 93 s of motion, at most 100 s
    assert f"about {(raw + program) * BYTES_PER_ROW_HELD / 2**20:.0f} MB" in message
    # what is available: half of what the limit leaves, in MB (under 1 GB)
    available = message.split("free to this process now")[0].rsplit("half of the ", 1)[1].strip()
    assert available.endswith(" MB") and 0 < float(available[:-3]) < LIMIT_BYTES / 2**20
    assert seconds < 30  # refused before any planning (the run itself takes far longer)


@pytest.mark.slow
def test_a_cell_that_fits_still_runs_under_the_limit(tmp_path):
    # the paper cell with max_duration 30 s: 30 001 samples, about 72 MB estimated
    small = _cell(tmp_path, "small", 0.001, 30.0)
    done, _ = _check(small, LIMIT_BYTES)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("GO  paper-table2")


_PEAK_CHILD = r"""
import json, sys
from coordmotion.planner.cell import load_cell, estimate_work
from coordmotion.planner.pipeline import plan

def vm(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024

cell = load_cell(sys.argv[1])  # validation: the estimate is made here, before the run
size_at_validation, rss_at_validation = vm("VmSize"), vm("VmRSS")
p = plan(cell)
print(json.dumps({"rows": int(p.raw.trajectory.joints.shape[0]), "go": p.go,
                  "estimate": estimate_work(cell).memory_bytes,
                  "address_space_growth": vm("VmPeak") - size_at_validation,
                  # VmHWM, not ru_maxrss: Linux keeps ru_maxrss across exec, so a child of a large
                  # pytest worker would start at the worker's peak (591 MB measured once in the suite)
                  "resident_growth": vm("VmHWM") - rss_at_validation}))
"""


@pytest.mark.slow
def test_the_estimate_is_not_below_the_measured_peak(tmp_path):
    # the paper cell at 0.1 ms with max_duration just over its motion (23.3 s): 240 001 samples
    # estimated, about 232 800 rows planned; the peak measured from validation on, the lazy
    # imports of the repair included, as a limit would see it
    cell_path = _cell(tmp_path, "tight", 1e-4, 24.0)
    done = subprocess.run([sys.executable, "-c", _PEAK_CHILD, str(cell_path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    m = json.loads(done.stdout)
    assert m["go"] and 0.95 * 240_001 < m["rows"] <= 240_001
    # the motion is estimated at 25.8 s, capped at max_duration: 240 001 raw and program rows, no
    # densified path at 0.02 mm a sample
    assert m["estimate"] == 2 * 240_001 * BYTES_PER_ROW_HELD
    assert m["estimate"] >= m["address_space_growth"], m
    assert m["estimate"] >= m["resident_growth"], m
    # and per row, without the slack of max_duration over the motion
    assert 2 * BYTES_PER_ROW_HELD * m["rows"] >= m["address_space_growth"], m


# --- not enough memory: exit 2 with what is needed and what is there, never exit 1 or 3 ---------


@pytest.mark.parametrize("limit_mb", [60, 100, 150])
def test_a_limit_too_small_to_load_the_planner_is_exit_2(limit_mb):
    # below cli.STARTUP_ADDRESS_SPACE_BYTES (160 MB): before, numpy's BLAS exited the process
    # with status 1 ("OpenBLAS error: Memory allocation still failed") or a MemoryError was exit 3
    done = subprocess.run([sys.executable, "cli.py", "check", "--quiet", str(PAPER_CELL)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, preexec_fn=_limited(limit_mb * 2**20))
    assert done.returncode == 2, done.stderr[-2000:]
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert message.startswith(f"error: {PAPER_CELL}: not enough memory for this cell (about 160 MB")
    assert f", {limit_mb - 1} MB available" in message or f", {limit_mb} MB available" in message


@pytest.mark.parametrize("raised", [MemoryError(), ImportError("libgfortran.so.5: failed to map segment from shared object")])
def test_running_out_of_memory_during_a_run_is_exit_2_with_the_figures(monkeypatch, capsys, raised):
    from coordmotion import cli
    import coordmotion.planner.pipeline

    def plan(*args, **kwargs):
        raise raised

    monkeypatch.setattr(coordmotion.planner.pipeline, "plan", plan)
    monkeypatch.setattr(cli, "_address_space_limited", lambda: True)
    assert cli.main(["check", "--quiet", str(PAPER_CELL)]) == 2
    message = capsys.readouterr().err.strip()
    assert len(message.splitlines()) == 1, message
    assert message.startswith(f"error: {PAPER_CELL}: not enough memory for this cell (about ")
    assert " needed, " in message and " available" in message and "raise the limit" in message
