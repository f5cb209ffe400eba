"""Text fit for a one-line message, an output file or a figure: escaped, bounded, wrapped.

The lowest layer of the planner: no numpy, no other module of ours. The cell loader, the
reports, the export and the sweep all show a user's text (a cell name, a path, a bad value)
through these, so a control character or a 1 MB string never reaches a terminal, an AS comment
or an XML attribute as it is.
"""

from __future__ import annotations

import os

#: Longest value echoed in a message (characters): a 1 MB string must not give a 1 MB line.
ECHO_CHARS = 60


def wrap_words(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken between words (a longer word
    stands on its own line); one empty line for an empty text. For the AS comments and the
    figures' notes."""
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return lines + [line]


def shown_text(text: object, limit: int = ECHO_CHARS) -> str:
    """``text`` fit for a one-line message: control characters and undecodable bytes of a path
    escaped (\\n, \\x1b, \\udcff), at most ``limit`` characters shown."""
    text = str(text)
    if len(text) > limit:
        return escaped(text[:limit]) + f"... ({len(text)} characters)"
    return escaped(text)


def escaped(text: str) -> str:
    """``text`` with control characters and undecodable bytes (lone surrogates) escaped, whole."""
    if text.isprintable():
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)\
        .encode("utf-8", "backslashreplace").decode("utf-8")


def shown_path(path: object) -> str:
    """A path for a message or an output file: undecodable bytes and control characters escaped."""
    return shown_text(os.fspath(path) if isinstance(path, os.PathLike) else path, limit=4096)
