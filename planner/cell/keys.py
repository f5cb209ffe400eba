"""Checking a parsed TOML document key by key, in the cell loader's words.

Public, for every reader of a TOML input that should speak as the cell loader does (the cell
file's own keys in :mod:`planner.cell.table`, the controllers' keys, a sweep file in
:mod:`planner.sweep.spec`): a :class:`Reader` whose errors are :class:`CellError` naming the
file and the key path, a close-match suggestion for a misspelt key, and the description of a
value of the wrong kind. One home for each wording.
"""

from __future__ import annotations

import difflib
import math

from coordmotion.planner.cell.model import CellError
from coordmotion.planner.text import shown_text


class Reader:
    """Checks one parsed TOML document; every error names the file (``path``) and the key path."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, key: str, message: str) -> CellError:
        """The error for ``key`` (a key path, or "" for the whole file): raise what this returns."""
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        return CellError(where + message)

    def number(self, raw: object, key: str) -> float:
        """``raw`` as a finite float; a boolean, a string, a huge integer or NaN is refused."""
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.fail(key, f"expected a number, got {describe(raw)}")
        try:
            value = float(raw)
        except OverflowError:  # a TOML integer beyond float range (10**400)
            raise self.fail(key, f"expected a finite number, got an integer of {len(str(abs(raw)))} digits") from None
        if not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {raw!r}")
        return value


def join_key(prefix: str, name: str) -> str:
    """The key path ``prefix.name``, the name as TOML would write it (:func:`key_text`)."""
    shown = key_text(name)
    return f"{prefix}.{shown}" if prefix else shown


def key_text(name: object) -> str:
    """A key as TOML would write it: bare when it can be, else quoted (so a message stays one line)."""
    name = str(name)
    if name and all(c.isascii() and (c.isalnum() or c in "_-") for c in name):
        return name
    return '"' + name.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'


def suggest(name: str, choices) -> str:
    """"; did you mean 'x'?" for the closest of ``choices`` (case aside), else the whole list."""
    choices = [str(c) for c in choices]
    by_lower = {c.lower(): c for c in choices}  # "ZD130S" and "a" are close to "zd130s" and "A"
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[close[0]]!r}?" if close else f"; expected one of {', '.join(choices)}"


def describe(raw: object) -> str:
    """What a TOML value is, for "expected X, got <this>": its kind, and its value if short."""
    if isinstance(raw, bool):
        return f"a boolean ({str(raw).lower()})"
    if isinstance(raw, str):
        return f"a string ('{shown_text(raw)}')"
    if isinstance(raw, dict):
        return "a table"
    if isinstance(raw, list):
        return f"a list of {len(raw)}"
    return f"{type(raw).__name__} ({raw!r})"


def shown_number(raw: object) -> str:
    """A number as the file wrote it; an integer of 18 digits or more in 6 significant ones."""
    if isinstance(raw, int) and abs(raw) >= 10**17:
        return f"{float(raw):.6g}"
    return f"{raw!r}"
