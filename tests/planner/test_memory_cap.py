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

from coordmotion.planner.cell import BYTES_PER_SAMPLE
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
    # 0.1 ms and speeds / 2: about 465 000 raw rows of some 2 kB each at the peak, about 1 GB,
    # more than the whole limit; 50 s of max_duration: 500 001 samples, 1.2 GB estimated
    big = _cell(tmp_path, "big", 1e-4, 50.0, slow_down=2.0)
    work_gb = 500_001 * BYTES_PER_SAMPLE / 2**30
    assert work_gb * 2**30 > LIMIT_BYTES  # by hand: it cannot fit under the limit
    done, seconds = _check(big, LIMIT_BYTES)
    assert done.returncode == 2, done.stderr[-2000:]
    assert done.stdout == ""  # no partial report
    message = done.stderr.strip()
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert str(big) in message and ": max_duration:" in message
    assert "sample_time 0.0001 s" in message and "max_duration 50 s" in message
    assert f"about {work_gb:.1f} GB" in message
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
import json, resource, sys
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
                  "resident_growth": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - rss_at_validation}))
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
    assert m["estimate"] == 240_001 * BYTES_PER_SAMPLE  # no densified path at 0.02 mm a sample
    assert m["estimate"] >= m["address_space_growth"], m
    assert m["estimate"] >= m["resident_growth"], m
    # and per row, without the slack of max_duration over the motion
    assert BYTES_PER_SAMPLE * m["rows"] >= m["address_space_growth"], m
