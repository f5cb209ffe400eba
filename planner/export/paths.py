"""Output paths never alias inputs, and the hidden names the writers use.

Before any work each command compares every path it will write (``check --junit``, each file of
``plan --out`` and ``sweep --out``) with every path it reads (the cells, the sweep file and its
base cell) and with its other outputs (standard output and error among them, where those are
files): two paths are the same file when they resolve to the same place (symbolic links
followed) or name the same device and inode (hard links). A clash is an input error naming both.

The writers' temporary files are hidden names ``.cm-<12 hex>.<pid>.<tail>.partial`` (a file or
folder being built) and ``.cm-<12 hex>.<pid>.<tail>.old`` (a previous output being replaced); a
kill can leave one behind, and the next run into that folder removes it once process ``pid`` is
gone (:func:`leftover_pid`).
"""

from __future__ import annotations

import hashlib
import os
import re
import stat
import sys
from dataclasses import dataclass
from pathlib import Path

from coordmotion.planner.cell import shown_path


class OutputFolderError(ValueError):
    """An output path the tool may not write (it holds files that are not the tool's, it is an
    input of the run, it is not a regular file)."""


@dataclass(frozen=True)
class Named:
    """A path of the run and what it is there, for a message ("--junit", "the cell")."""

    role: str
    path: str | Path


def _keys(path: str | Path) -> set[tuple]:
    """What identifies the file at ``path``: its resolved path, and its device and inode where it
    exists (a hard link has another path but the same inode)."""
    keys: set[tuple] = {("path", os.path.realpath(path))}
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return keys
    keys.add(("inode", st.st_dev, st.st_ino))
    return keys


def _stream_keys() -> list[tuple[str, set[tuple]]]:
    """Standard output and error where they are regular files (a shell's ``> file``)."""
    out = []
    for role, stream in (("standard output", sys.stdout), ("standard error", sys.stderr)):
        try:
            st = os.fstat(stream.fileno())
        except (OSError, ValueError, AttributeError):
            continue
        if stat.S_ISREG(st.st_mode):
            out.append((role, {("inode", st.st_dev, st.st_ino)}))
    return out


def _how(a: str | Path, b: str | Path) -> str:
    if os.fspath(a) == os.fspath(b):
        return ""
    if os.path.realpath(a) == os.path.realpath(b):
        return " (the same file through a symbolic link or another path)"
    return " (the same file: a hard link)"


def check_apart(outputs: list[Named], inputs: list[Named], streams: bool = True) -> None:
    """Raise :class:`OutputFolderError` where an output is an input or another output."""
    keyed_inputs = [(n, _keys(n.path)) for n in inputs]
    keyed_outputs = [(n, _keys(n.path)) for n in outputs]
    for i, (out, keys) in enumerate(keyed_outputs):
        for other, other_keys in keyed_inputs:
            if keys & other_keys:
                raise OutputFolderError(
                    f"{shown_path(out.path)}: {out.role} is {other.role} {shown_path(other.path)}"
                    f"{_how(out.path, other.path)}; writing it would overwrite an input: "
                    "expected an output path apart from every input")
        for other, other_keys in keyed_outputs[i + 1:]:
            if keys & other_keys:
                raise OutputFolderError(
                    f"{shown_path(out.path)}: {out.role} is also {other.role} {shown_path(other.path)}"
                    f"{_how(out.path, other.path)}; expected every output in a file of its own")
        for role, stream_keys in (_stream_keys() if streams else ()):
            if keys & stream_keys:
                raise OutputFolderError(
                    f"{shown_path(out.path)}: {out.role} is the file {role} goes to; "
                    "expected every output in a file of its own")


def hidden_stem(name: str) -> str:
    """A short hidden prefix for the temporary siblings of ``name``: a 240-character name plus a
    process id and a random tail would pass the 255-byte name limit of most file systems."""
    return ".cm-" + hashlib.sha1(os.fsencode(name)).hexdigest()[:12]


_LEFTOVER = re.compile(r"\.cm-[0-9a-f]{12}\.([0-9]{1,10})\.[A-Za-z0-9_]*\.(partial|old)\Z")


def leftover_pid(name: str) -> int | None:
    """The process id in a writer's hidden temporary name, or None for any other name."""
    m = _LEFTOVER.match(name)
    return int(m.group(1)) if m else None


def process_gone(pid: int) -> bool:
    """True where no process ``pid`` runs (a leftover of it can go); a process of another user
    counts as running."""
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # OverflowError: over any process id there is
        return True
    except PermissionError:
        return False
    return False
