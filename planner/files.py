"""Reading a user's file safely: a regular file only, bounded in size, and the message when not.

The inputs the tool reads (a cell, a sweep file, a program CSV, an output folder's marker
file) go through :func:`open_bounded`, so a device, a FIFO or a huge file is refused before any
read, and :func:`unreadable` words why a file cannot be read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from coordmotion.planner.text import shown_path


def unreadable(exc: OSError, shown: str, what: str) -> str:
    """The message for a file that cannot be read (``exc`` from opening or reading it): missing,
    a folder, or the operating system's reason; ``what`` is what the file was expected to be."""
    if isinstance(exc, FileNotFoundError):
        return f"{shown}: no such file; expected {what}"
    if isinstance(exc, IsADirectoryError):
        return f"{shown}: is a folder, expected {what}"
    return f"{shown}: cannot read ({exc.strerror})"


def open_bounded(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of the regular file at ``path``, at most ``limit`` of them: a device, a FIFO or
    a folder is refused before any read (O_NONBLOCK: a FIFO without a writer does not block).

    Raises OSError subclasses for a missing file; ValueError (with the path) for the rest.
    """
    shown = shown_path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "Is a directory", str(path))
        if not stat.S_ISREG(mode):
            kind = ("a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                    "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a special file")
            raise ValueError(f"{shown}: is {kind}, not a regular file; expected {what}")
        chunks, size = [], 0
        # the first read asks for the whole file (one allocation of its size; a later chunk only
        # if it grew), so the bytes are held once: b"".join of one chunk is that chunk
        first = min(os.fstat(fd).st_size, limit) + 1
        while size <= limit:
            chunk = os.read(fd, min(first if not chunks else 1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise ValueError(f"{shown}: larger than {limit:,} bytes; expected {what}")
        return b"".join(chunks)
    finally:
        os.close(fd)
