"""Writing files: a plan's outputs into a folder that appears whole or not at all.

Only this module writes files (docs/cell-format.md, "Output folder"). :func:`write_folder` builds everything in a temporary sibling
folder and renames it into place at the end, so a bad input, a failed run or a killed process
never leaves a partial output folder. It writes only into a folder that is new, empty or a
previous output of this tool (marked by :data:`MARKER`), and never deletes a file it did not
write; output files are regular files only (:func:`check_output_file`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import stat
import tempfile
from pathlib import Path


from coordmotion.planner.cell import open_bounded, shown_path, shown_text
from coordmotion.planner.export import kawasaki, plots
from coordmotion.planner.export.csv import csv_text
from coordmotion.planner.report.json import to_dict
from coordmotion.planner.types import Plan

def plan_files(plan: Plan) -> dict[str, str | bytes]:
    """Every output file of a plan: name -> content."""
    files: dict[str, str | bytes] = {
        "raw.csv": csv_text(plan.raw.trajectory),
        "report.json": json.dumps(to_dict(plan), indent=2, allow_nan=False) + "\n",
    }
    if plan.program is not None:
        files["program.csv"] = csv_text(plan.program)
    files.update(extra_files(plan))
    return files


def extra_files(plan: Plan) -> dict[str, str | bytes]:
    """Kawasaki AS programs and plots, where those writers are available."""
    out: dict[str, str | bytes] = {}
    if plan.program is not None:
        out.update(kawasaki.as_programs(plan))
    out.update(plots.figures(plan))
    return out


#: The file that marks a folder as this tool's output; it lists the files the tool wrote there,
#: so a later plan replaces exactly those and nothing of the user's.
MARKER = ".coordmotion"
_MARKER_TOOL = "coordmotion plan output"


class OutputFolderError(ValueError):
    """An output folder the tool may not write into (it holds files that are not the tool's)."""


def _hidden_stem(out: Path) -> str:
    """A short hidden name for ``out``'s temporary siblings: a 240-character folder name plus a
    process id and a random tail would pass the 255-byte name limit of most file systems."""
    return ".cm-" + hashlib.sha1(os.fsencode(out.name)).hexdigest()[:12]


def marked_files(folder: Path) -> list[str] | None:
    """The file names a previous plan wrote into ``folder`` (from its marker), or None."""
    try:
        data = json.loads(_read_small(folder / MARKER))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("tool") != _MARKER_TOOL or not isinstance(data.get("files"), list):
        return None
    return [f for f in data["files"] if isinstance(f, str) and f and "/" not in f and f not in (".", "..")]


def _read_small(path: Path) -> str:
    # a marker is a few hundred bytes; a huge one, a FIFO or a device there is not ours
    return open_bounded(path, 64 * 1024, "a marker file").decode("utf-8")


def foreign_entries(folder: Path) -> list[str]:
    """Names in ``folder`` that this tool did not write (all of them if there is no marker)."""
    names = sorted(os.listdir(folder))
    ours = marked_files(folder)
    if ours is None:
        return names
    return [n for n in names if n != MARKER and n not in ours]


def check_output_folder(out_dir: str | Path, force: bool = False) -> None:
    """Raise :class:`OutputFolderError` unless ``out_dir`` may receive a plan: it does not exist,
    is empty, or holds only a previous plan's files (``force``: anything, only ours replaced)."""
    out = Path(out_dir)
    if os.path.lexists(out) and not out.exists():
        raise OutputFolderError(f"{shown_path(out)}: a broken symbolic link; expected a folder for the output files")
    if not out.exists():
        for parent in out.parents:  # the first existing ancestor must be a folder
            if parent.exists():
                if not parent.is_dir():
                    raise OutputFolderError(f"{shown_path(out)}: {shown_path(parent)} is a file, not a folder; "
                                            "expected a folder path for the output files")
                break
        return
    if not out.is_dir():
        raise OutputFolderError(f"{shown_path(out)}: exists and is not a folder; expected a folder for the output files")
    if force:
        return
    foreign = foreign_entries(out)
    if foreign:
        what = "holds files this tool did not write" if marked_files(out) is not None else \
            "is not empty and is not a previous plan output (no .coordmotion marker)"
        raise OutputFolderError(
            f"{shown_path(out)}: {what} (e.g. {shown_text(foreign[0])!s}, {len(foreign)} in all); "
            "choose a new or empty folder, or add --force to replace only this tool's files there")


def write_folder(out_dir: str | Path, files: dict[str, str | bytes], force: bool = False) -> None:
    """Write ``files`` into ``out_dir``: all of them appear at once, or none; nothing else there
    is ever deleted.

    A new, empty or previous-output folder is built as a hidden sibling and renamed into place
    (the previous one renamed away first; only its own files are removed, anything that
    appeared there meanwhile is moved back). With ``force`` a folder holding other files keeps
    them: each of our files is replaced on its own, stale files of ours are removed. Concurrent
    plans into one folder take turns under a lock on the parent folder.
    """
    out = Path(os.path.abspath(out_dir))
    if out.is_symlink() and out.is_dir():
        out = out.resolve()  # the target is written; the link stays a link
    check_output_folder(out, force)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = {**files, MARKER: json.dumps({"tool": _MARKER_TOOL, "files": sorted(files)}, indent=1) + "\n"}
    with _parent_lock(out.parent):
        check_output_folder(out, force)  # again: another plan may have written meanwhile
        _remove_stale_partials(out)
        if out.exists() and foreign_entries(out):  # --force onto a folder with the user's files
            _replace_in_place(out, files)
            return
        tmp = Path(tempfile.mkdtemp(prefix=f"{_hidden_stem(out)}.{os.getpid()}.", suffix=".partial", dir=out.parent))
        try:
            _write_files(tmp, files)
            os.chmod(tmp, 0o755)
            if out.exists():
                old = Path(tempfile.mkdtemp(prefix=f"{_hidden_stem(out)}.{os.getpid()}.", suffix=".old", dir=out.parent))
                os.replace(out, old)  # an empty folder is replaced by rename(2)
                os.replace(tmp, out)
                _drop_previous(old, out)
            else:
                os.replace(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


def write_plan(plan: Plan, out_dir: str | Path, force: bool = False) -> dict[str, str | bytes]:
    """Every output file of ``plan`` written into ``out_dir`` (as ``coordmotion plan --out``
    does, under the same rules as :func:`write_folder`); returns what was written."""
    files = plan_files(plan)
    write_folder(out_dir, files, force=force)
    return files


def _write_files(folder: Path, files: dict[str, str | bytes]) -> None:
    for name, content in files.items():
        mode = "wb" if isinstance(content, bytes) else "w"
        with open(folder / name, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": "\n"})) as f:
            f.write(content)


def _drop_previous(old: Path, out: Path) -> None:
    """Remove a previous output renamed to ``old``: its own files only; anything else (a file
    someone put there after the check) goes back into ``out``, or stays in ``old`` on a clash."""
    ours = set(marked_files(old) or ()) | {MARKER}
    for name in os.listdir(old):
        entry = old / name
        if name in ours and entry.is_file() and not entry.is_symlink():
            entry.unlink()
        elif not os.path.lexists(out / name):
            os.rename(entry, out / name)
    try:
        old.rmdir()
    except OSError:
        pass  # a clash: kept, never deleted


def _replace_in_place(out: Path, files: dict[str, str | bytes]) -> None:
    """--force into a folder with other files: each file of ours atomically, the user's kept."""
    previous = set(marked_files(out) or ())
    for name, content in files.items():
        if name != MARKER:
            _write_atomic(out / name, content)
    for name in previous - set(files):
        stale = out / name
        if stale.is_file() and not stale.is_symlink():
            stale.unlink()
    _write_atomic(out / MARKER, files[MARKER])  # last: the marker lists what is there


@contextlib.contextmanager
def _parent_lock(parent: Path):
    """An exclusive lock on the parent folder itself (no lock file left behind)."""
    fd = os.open(parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def _remove_stale_partials(out: Path) -> None:
    """Remove the half-written folders of earlier runs for ``out`` whose process is gone."""
    stem = _hidden_stem(out)
    for partial in out.parent.glob(f"{stem}.*.partial"):
        try:
            pid = int(partial.name[len(stem) + 1:].split(".")[0])
            os.kill(pid, 0)  # still running: leave it alone
        except ProcessLookupError:
            shutil.rmtree(partial, ignore_errors=True)
        except (ValueError, PermissionError):
            continue


def partial_name(out: str | Path, pid: int, tail: str) -> str:
    """The hidden name a writer with process ``pid`` gives its half-written copy of ``out``."""
    return f"{_hidden_stem(Path(os.path.abspath(out)))}.{pid}.{tail}.partial"


def check_output_file(path: str | Path) -> None:
    """Raise OutputFolderError unless ``path`` can be a regular output file: a device, a FIFO
    or a folder there is never replaced."""
    path = Path(path)
    if str(path) in ("", "."):
        raise OutputFolderError(f"{shown_path(path)!s}: expected a file name")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputFolderError(f"{shown_path(path)}: cannot use it as an output file ({exc.strerror})") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputFolderError(f"{shown_path(path)}: is {_kind(st.st_mode)}, not a regular file; "
                                "expected a file name for the output")
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputFolderError(f"{shown_path(path)}: {shown_path(parent)} is a file, not a folder")
            break


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def write_file(path: str | Path, content: str) -> None:
    """Write one text file atomically (a temporary sibling renamed into place); only ever a
    regular file (see :func:`check_output_file`)."""
    check_output_file(path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_atomic(path, content)


def _write_atomic(path: Path, content: str | bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=_hidden_stem(path) + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(content if isinstance(content, bytes) else content.encode("utf-8"))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
