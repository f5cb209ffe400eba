"""Hostile sweeps, under tests/test_hostile.py's harness (a subprocess, a time bound, a memory
bound, the folder hashed before and after): the sweep file and its base cell read like a cell,
axis values finite and in their key's range, --workers capped, a scheduler that does not answer
as one, and too little memory. Each ends in exit 2 with one line naming the file and the key,
and no output folder is made.
"""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
import threading

import pytest

from tests.helpers import PAPER_CELL
from tests.test_hostile import ROOT, TIMEOUT_S, error_line, tree

#: The memory bound of every run here (address space, bytes): a sweep that got past its
#: checks would need more than this only for a grid far beyond these.
MEMORY_BOUND = 1 << 30


def sweep_cli(*args, cwd, address_space: int = MEMORY_BOUND) -> subprocess.CompletedProcess:
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run([sys.executable, str(ROOT / "cli.py"), "sweep", *map(str, args), "--quiet"], cwd=cwd,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=TIMEOUT_S, preexec_fn=limit)


@pytest.fixture()
def work(tmp_path):
    (tmp_path / "base.toml").write_bytes(PAPER_CELL.read_bytes())
    os.mkfifo(tmp_path / "fifo")  # no writer: reading it would block for ever
    return tmp_path


def write_sweep(folder, axis: str, cell: str = "base.toml", name: str = "sweep.toml"):
    (folder / name).write_text(f'cell = "{cell}"\n[[axis]]\n{axis}\n', encoding="utf-8")
    return name


SPEED = 'key = "robots.B.speed"\nvalues = [200.0]'


def refused(work, *args, address_space: int = MEMORY_BOUND) -> str:
    """The one error line of ``sweep ARGS --out out``: exit 2, nothing written."""
    before = tree(work)
    result = sweep_cli(*args, "--out", "out", cwd=work, address_space=address_space)
    assert result.returncode == 2, result.stderr
    assert tree(work) == before  # no output folder, no file changed
    return error_line(result)


@pytest.mark.parametrize("cell, kind", [("/dev/zero", "a device"), ("fifo", "a FIFO (named pipe)")])
def test_a_base_cell_that_is_a_device_or_a_fifo_is_refused_unread(work, cell, kind):
    line = refused(work, write_sweep(work, SPEED, cell=cell))
    assert line.startswith(f"error: sweep.toml: cell: {cell}: is {kind}, not a regular file"), line


def test_a_sweep_file_that_is_a_fifo_is_refused_unread(work):
    line = refused(work, "fifo")
    assert line.startswith("error: fifo: is a FIFO (named pipe), not a regular file"), line


def test_a_base_cell_over_the_cell_bound_is_refused(work):
    (work / "big.toml").write_bytes(PAPER_CELL.read_bytes() + b"# " + b"x" * 2_000_000 + b"\n")
    line = refused(work, write_sweep(work, SPEED, cell="big.toml"))
    assert "sweep.toml: cell: big.toml: larger than 1,000,000 bytes" in line


@pytest.mark.parametrize("axis, where, expected", [
    ('key = "robots.B.task_frame[0]"\nfrom = -1e308\nto = 1e308\nsteps = 3', "axis[0].to",
     "expected to - from to be a finite number"),
    ('key = "robots.B.task_frame[0]"\nfrom = -1e300\nto = 1e300\nsteps = 3', "axis[0].from",
     "-1e+300 is outside what robots.B.task_frame[0] accepts"),
    ('key = "robots.B.speed"\nfrom = -5.0\nto = 10.0\nsteps = 4', "axis[0].from",
     "-5 is outside what robots.B.speed accepts"),
    ('key = "robots.B.task_frame[0]"\nvalues = [-1e308, 1e308]', "axis[0].values",
     "expected numbers whose spread is a finite number"),
    ('key = "obstacles[0].min[0]"\nvalues = [1.0]', "axis[0].key", "obstacles is empty in the cell"),
    ('key = "controllers.A.ready_out"\nvalues = [1.0]', "axis[0].key", "controllers.A is not in the cell;"),
], ids=["span-overflows", "out-of-range-ends", "out-of-range-from", "values-span-overflows", "empty-list",
        "absent-table"])
def test_axis_values_and_keys_name_the_sweep_file_and_the_key(work, axis, where, expected):
    line = refused(work, write_sweep(work, axis))
    assert line.startswith(f"error: sweep.toml: {where}: ") and expected in line, line
    assert "from 0 to -1" not in line
    assert "handshakes" not in line and "placeholder" not in line  # the parsed cell's own names


@pytest.mark.parametrize("workers", ["100000", "-1", "two"])
def test_workers_beyond_the_cap_of_check_are_refused(work, workers):
    line = refused(work, write_sweep(work, SPEED), "--workers", workers)
    assert line == f"error: --workers: expected a whole number of worker processes from 0 (0: in this process) " \
                   f"to 64, got '{workers}'"


def _listener(kind: str) -> tuple[int, socket.socket]:
    """A loopback TCP server that is not a Dask scheduler: it says nothing, or answers HTTP."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            if kind == "http":
                conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
                conn.close()
            else:
                held.append(conn)  # accepted, never answered

    threading.Thread(target=serve, daemon=True).start()
    return server.getsockname()[1], server


@pytest.mark.parametrize("kind, expected", [
    ("silent", "it accepted the connection but sent no Dask handshake within --connect-timeout 1 s"),
    ("http", "it answered, but not as a Dask scheduler does"),
    ("closed", "cannot connect (Connection refused)"),
])
def test_a_scheduler_that_does_not_answer_as_one_is_exit_2_within_the_timeout(work, kind, expected):
    if kind == "closed":
        probe = socket.socket()
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()
        server = None
    else:
        port, server = _listener(kind)
    try:
        line = refused(work, write_sweep(work, SPEED), "--scheduler", f"tcp://127.0.0.1:{port}",
                       "--connect-timeout", "1")
    finally:
        if server is not None:
            server.close()
    assert line.startswith(f"error: --scheduler: no Dask scheduler at 'tcp://127.0.0.1:{port}': "), line
    assert expected in line, line


def test_a_real_scheduler_passes_the_probe():
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    from planner.sweep.engines import check_engine

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", dashboard_address=None) as cluster:
        check_engine(cluster.scheduler_address, 5.0)  # raises CellError if the probe refused it


@pytest.mark.parametrize("seconds", ["0", "-1", "nan", "1e9"])
def test_a_connect_timeout_out_of_range_is_refused(work, seconds):
    line = refused(work, write_sweep(work, SPEED), "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", seconds)
    assert line.startswith("error: --connect-timeout: expected seconds above 0 and at most 3600"), line


def test_too_little_address_space_is_exit_2_not_enough_memory_before_any_work(work):
    # 300 MB: a sweep got its points done and then lost its map to OpenBLAS (or an import of a
    # shared library failed); now it stops first, with no folder
    line = refused(work, write_sweep(work, SPEED), address_space=300_000 * 1024)
    assert line.startswith("error: not enough memory for a sweep (320 MB of address space a process needed, "
                           "293 MB allowed by ulimit -v)"), line


def test_a_point_out_of_memory_is_an_error_row_and_the_sweep_still_finishes(work, monkeypatch, capsys):
    import cli
    import planner.pipeline

    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(planner.pipeline, "plan", no_memory)
    sweep = work / write_sweep(work, 'key = "robots.B.speed"\nvalues = [100.0, 200.0]')
    code = cli.main(["sweep", str(sweep), "--out", str(work / "out"), "--workers", "0", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2  # not 1: no point was found no-go
    assert "error 2 (2 not enough memory)" in out
    assert err.startswith(f"error: {sweep}: not enough memory for 2 of the points")
    rows = (work / "out" / "results.csv").read_text(encoding="utf-8").splitlines()[1:]
    assert [r.split(",")[2] for r in rows] == ["error", "error"]
    assert all("not enough memory for this point (MemoryError)" in r for r in rows)
    assert (work / "out" / "summary.txt").exists() and (work / "out" / "map.png").exists()
