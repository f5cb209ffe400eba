"""The sweep's folder: what is kept as points finish, and the files written at the end.

Nothing is lost: each finished point is appended to a journal and fsynced before anything else
happens, and results.csv grows in grid order (a row as soon as every earlier point is in). A
killed sweep rerun with the same sweep file and folder reads the journal back and runs only the
points that are missing; the final files are a function of the sweep file and the results alone,
so they are the same as an uninterrupted run's.

Nothing is overwritten: the folder must be new, empty, or one this sweep wrote (a marker records
the sweep file's and the base cell's hash); a folder holding anything else is refused.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from coordmotion.planner.cell import CellError
from coordmotion.planner.sweep.point import PointResult
from coordmotion.planner.sweep.spec import Sweep

MARKER = ".coordmotion-sweep.json"
JOURNAL = ".coordmotion-sweep.journal"
MARKER_FORMAT = "coordmotion.sweep/1"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
SUMMARY = "summary.txt"
BEST = "best.toml"
MAP = "map.png"
OUR_FILES = {MARKER, JOURNAL, RESULTS_CSV, RESULTS_PARQUET, SUMMARY, BEST, MAP}
_TMP_SUFFIX = ".partial"
RESULT_COLUMNS = ("verdict", "duration_s", "raw_duration_s", "max_distance_error_mm", "binding",
                  "worst_use", "reason")


def columns(sweep: Sweep) -> list[str]:
    """results.csv's header: the contract's columns, the axis keys after ``point``."""
    return ["point", *(a.key for a in sweep.axes), *RESULT_COLUMNS]


def open_folder(out: Path, sweep: Sweep) -> dict[int, PointResult]:
    """Make ``out`` ready for ``sweep`` and return the points it already holds (index -> row)."""
    if out.exists() and not out.is_dir():
        raise CellError(f"{out}: --out: exists and is not a folder; expected a folder for the sweep's files")
    if not out.exists():
        try:
            out.mkdir(parents=True)
        except OSError as exc:
            raise CellError(f"{out}: --out: cannot make the folder ({exc.strerror or exc})") from None
    entries = sorted(os.listdir(out))
    if MARKER not in entries:
        if entries:
            raise CellError(f"{out}: --out: the folder holds files this sweep did not write "
                            f"({', '.join(entries[:3])}{', ...' if len(entries) > 3 else ''}); "
                            "expected a new or empty folder, or one of this sweep's to resume")
        write_atomic(out / MARKER, json.dumps({"format": MARKER_FORMAT, "sweep": sweep.path,
                                                "digest": sweep.digest}, indent=2) + "\n")
        return {}
    try:
        marker = json.loads((out / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CellError(f"{out / MARKER}: unreadable ({exc}); expected this sweep's marker") from None
    if not isinstance(marker, dict) or marker.get("digest") != sweep.digest:
        raise CellError(f"{out}: --out: the folder holds the results of another sweep file or base "
                        f"cell ({marker.get('sweep') if isinstance(marker, dict) else '?'}); expected "
                        "the same sweep file and cell to resume, or a new folder")
    strangers = [e for e in entries if e not in OUR_FILES and not e.endswith(_TMP_SUFFIX)]
    if strangers:
        raise CellError(f"{out}: --out: the folder also holds files this sweep did not write "
                        f"({', '.join(strangers[:3])}); move them away or use a new folder")
    for e in entries:
        if e.endswith(_TMP_SUFFIX):  # a final file that a kill cut short
            os.unlink(out / e)
    return _read_journal(out / JOURNAL, sweep.size)


def _read_journal(path: Path, size: int) -> dict[int, PointResult]:
    done: dict[int, PointResult] = {}
    if not path.exists():
        return done
    raw = path.read_bytes()
    good = 0
    for line in raw.splitlines(keepends=True):
        if not line.endswith(b"\n"):
            break  # the last line of a killed run, cut short
        try:
            row = PointResult(**json.loads(line))
        except (ValueError, TypeError):
            break
        if not 0 <= row.point < size:
            break
        done[row.point] = row
        good += len(line)
    if good != len(raw):
        with open(path, "r+b") as f:
            f.truncate(good)
            os.fsync(f.fileno())
    return done


class ResultsWriter:
    """Keeps the journal and results.csv up to date as points finish, in any order."""

    def __init__(self, out: Path, sweep: Sweep, values: list[tuple[float, ...]], done: dict[int, PointResult]):
        self.out, self.sweep, self.values = out, sweep, values
        self.done = dict(done)
        self.next = 0  # results.csv holds points 0 .. next - 1
        while self.next in self.done:
            self.next += 1
        # results.csv is rebuilt from the journal: a killed run may have left it behind the journal
        write_atomic(out / RESULTS_CSV, self._csv_text(range(self.next), header=True))
        self.journal = open(out / JOURNAL, "ab")
        self.csv = open(out / RESULTS_CSV, "a", encoding="utf-8", newline="")

    def add(self, row: PointResult) -> None:
        self.journal.write(json.dumps(row.as_dict(), allow_nan=False).encode("utf-8") + b"\n")
        self.journal.flush()
        os.fsync(self.journal.fileno())
        self.done[row.point] = row
        start = self.next
        while self.next in self.done:
            self.next += 1
        if self.next > start:
            self.csv.write(self._csv_text(range(start, self.next), header=False))
            self.csv.flush()
            os.fsync(self.csv.fileno())

    def close(self) -> None:
        self.journal.close()
        self.csv.close()

    def rows(self) -> list[PointResult]:
        return [self.done[i] for i in sorted(self.done)]

    def _csv_text(self, indices, header: bool) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        if header:
            w.writerow(columns(self.sweep))
        for i in indices:
            r = self.done[i]
            w.writerow([i, *(_number(v) for v in self.values[i]), r.verdict, _number(r.duration_s),
                        _number(r.raw_duration_s), _number(r.max_distance_error_mm), r.binding,
                        _number(r.worst_use), r.reason])
        return buf.getvalue()


def _number(value: float | None) -> str:
    return "" if value is None else repr(float(value))


def write_parquet(out: Path, sweep: Sweep, values: list[tuple[float, ...]], rows: list[PointResult]) -> bool:
    """results.parquet with the CSV's columns, typed; False where pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    table = {"point": pa.array([r.point for r in rows], pa.int64())}
    for k, axis in enumerate(sweep.axes):
        table[axis.key] = pa.array([values[r.point][k] for r in rows], pa.float64())
    for name in RESULT_COLUMNS:
        kind = pa.string() if name in ("verdict", "binding", "reason") else pa.float64()
        table[name] = pa.array([getattr(r, name) for r in rows], kind)
    tmp = out / (RESULTS_PARQUET + _TMP_SUFFIX)
    pq.write_table(pa.table(table), tmp)
    _fsync_file(tmp)
    os.replace(tmp, out / RESULTS_PARQUET)
    return True


def write_atomic(path: Path, content: str | bytes) -> None:
    """Write a final file so that a kill leaves either the old one or the new one, never half."""
    tmp = path.with_name(path.name + _TMP_SUFFIX)
    with open(tmp, "wb") as f:
        f.write(content.encode("utf-8") if isinstance(content, str) else content)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def remove_stale(out: Path, name: str) -> None:
    """A final file an earlier run of the same sweep wrote but this result does not have."""
    try:
        os.unlink(out / name)
    except FileNotFoundError:
        pass
