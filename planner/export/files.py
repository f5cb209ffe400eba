"""One output file, a regular file only, written atomically: ``check --junit`` and the files of
the output folders (:mod:`~planner.export.folder`, the sweep's folder).

A file is written to a hidden temporary sibling (:mod:`~planner.export.paths` names it with the
writer's process id) and renamed into place, so a kill leaves the old file or the new one and at
most that hidden sibling, which the next write of the same file removes. A device, a FIFO or a
folder is never replaced, nor an input of the run or a file a tool marker lists; a symbolic link
is written through (its target replaced, the link kept).
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from coordmotion.planner.cell import shown_path
from coordmotion.planner.export.marker import tool_marker_listing
from coordmotion.planner.export.paths import Named, OutputFolderError, check_apart, hidden_stem, leftover_pid, process_gone


def partial_name(out: str | Path, pid: int, tail: str) -> str:
    """The hidden name a writer with process ``pid`` gives its half-written copy of ``out``."""
    return f"{hidden_stem(Path(os.path.abspath(out)).name)}.{pid}.{tail}.partial"


def check_output_file(path: str | Path, role: str = "the output file",
                      inputs: tuple[Named, ...] | list[Named] = ()) -> None:
    """Raise OutputFolderError unless ``path`` can be a regular output file: a device, a FIFO
    or a folder there is never replaced; nor one of ``inputs``, standard output or error, or a
    file of the tool's output folders (one their marker lists). A symbolic link is written
    through (:func:`write_file`); a broken one is refused."""
    path = Path(path)
    if str(path) in ("", "."):
        raise OutputFolderError(f"{shown_path(path)!s}: expected a file name")
    if os.path.lexists(path) and not os.path.exists(path):
        raise OutputFolderError(f"{shown_path(path)}: a broken symbolic link; expected a file name for the output")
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
    check_apart([Named(role, path)], list(inputs))
    real = Path(os.path.realpath(path))
    marker = tool_marker_listing(real)
    if marker is not None:
        raise OutputFolderError(f"{shown_path(path)}: is a file of the output folder {shown_path(real.parent)} "
                                f"(its {marker} marker lists it); writing it would break that output: "
                                "expected a file outside the tool's output folders")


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


def write_file(path: str | Path, content: str, role: str = "the output file",
               inputs: tuple[Named, ...] | list[Named] = ()) -> None:
    """Write one text file atomically (a temporary sibling renamed into place); only ever a
    regular file (see :func:`check_output_file`). A symbolic link is written through: its target
    is replaced, the link stays a link."""
    check_output_file(path, role, inputs)
    target = Path(os.path.realpath(path))
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers_of(target)
    write_atomic(target, content)


def remove_leftovers_of(path: Path) -> None:
    """Remove the hidden half-written copies of the file ``path`` that killed writers left."""
    for entry in path.parent.glob(f"{hidden_stem(path.name)}.*.partial"):
        pid = leftover_pid(entry.name)
        if pid is not None and process_gone(pid) and entry.is_file() and not entry.is_symlink():
            entry.unlink(missing_ok=True)


def write_atomic(path: Path, content: str | bytes, durable: bool = False) -> None:
    """Write the file ``path`` so that a kill leaves the old one or the new one, never half: a
    hidden temporary sibling (named for :func:`remove_leftovers_of`) renamed into place;
    ``durable``: fsynced before the rename."""
    fd, tmp = tempfile.mkstemp(prefix=f"{hidden_stem(path.name)}.{os.getpid()}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(content if isinstance(content, bytes) else content.encode("utf-8"))
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

