"""The marker of an output folder: which files the tool wrote there, and the proof.

A marker (``.coordmotion`` of a plan, ``.coordmotion-sweep.json`` of a sweep) lists every file
the tool wrote with its size and sha256. A listed file is the tool's only while it still has one
of its listed sizes and hashes: a copied or forged marker cannot make the tool replace or delete a
user's file of the same name, as that file does not have the listed content. A file the tool
appends to (a sweep's journal and results.csv) is the tool's while it starts with the listed
bytes. A file may carry two proofs for a moment: before the tool replaces its files it lists the
old and the new content, so a kill at any point leaves files the marker proves.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from pathlib import Path

from coordmotion.planner.cell import open_bounded

#: The marker of a plan's output folder and that of a sweep's.
PLAN_MARKER = ".coordmotion"
SWEEP_MARKER = ".coordmotion-sweep.json"
MARKERS = (PLAN_MARKER, SWEEP_MARKER)
#: A marker is a few kilobytes; a huge one, a FIFO or a device there is not the tool's.
_MARKER_BYTES = 1 << 20
_CHUNK = 1 << 20

#: One proof of a file: its size in bytes and the sha256 of its bytes (hex).
Proof = tuple[int, str]


def proof_of(content: str | bytes) -> Proof:
    data = content.encode("utf-8") if isinstance(content, str) else content
    return len(data), hashlib.sha256(data).hexdigest()


def read_marker(folder: Path, name: str) -> dict | None:
    """The JSON object of the marker ``folder/name``, or None (missing, unreadable, not JSON,
    not a regular file)."""
    try:
        data = json.loads(open_bounded(folder / name, _MARKER_BYTES, "a marker file").decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def listed(marker: dict | None) -> dict[str, list[Proof]]:
    """The files a marker lists -> their proofs (plain names only: no folder, no ``..``)."""
    if marker is None or not isinstance(marker.get("proof"), dict):
        return {}
    out: dict[str, list[Proof]] = {}
    for name, proofs in marker["proof"].items():
        if not _plain_name(name) or not isinstance(proofs, list):
            continue
        good = [(p[0], p[1]) for p in proofs if isinstance(p, list) and len(p) == 2 and
                isinstance(p[0], int) and not isinstance(p[0], bool) and p[0] >= 0 and isinstance(p[1], str)]
        if good:
            out[name] = good
    return out


def _plain_name(name: object) -> bool:
    return isinstance(name, str) and name not in ("", ".", "..") and "/" not in name and "\0" not in name


def proven(folder: Path, marker: dict | None, growing: frozenset[str] = frozenset()) -> set[str]:
    """The names in ``folder`` the marker proves the tool's: regular files (not links) whose size
    and sha256 are one of the listed; for a name in ``growing``, whose first bytes are."""
    out = set()
    for name, proofs in listed(marker).items():
        try:
            st = os.lstat(folder / name)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        for size, digest in proofs:
            if (st.st_size == size or (name in growing and st.st_size > size)) and \
                    _sha256_of_head(folder / name, size) == digest:
                out.add(name)
                break
    return out


def _sha256_of_head(path: Path, size: int) -> str | None:
    """sha256 of the first ``size`` bytes of ``path`` (a regular file, opened without following a
    link), or None where it cannot be read."""
    h = hashlib.sha256()
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        left = size
        while left > 0:
            chunk = os.read(fd, min(_CHUNK, left))
            if not chunk:
                return None
            h.update(chunk)
            left -= len(chunk)
    except OSError:
        return None
    finally:
        os.close(fd)
    return h.hexdigest()


def proof_of_file(path: Path) -> Proof | None:
    """The proof of the regular file at ``path`` as it is now (None: missing or not regular)."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISREG(st.st_mode):
        return None
    digest = _sha256_of_head(path, st.st_size)
    return None if digest is None else (st.st_size, digest)


def marker_text(head: dict, proofs: dict[str, list[Proof]]) -> str:
    """A marker: ``head`` (what the tool and the run were) with ``files`` (the sorted names) and
    ``proof`` (name -> [[bytes, sha256], ...])."""
    data = {**head, "files": sorted(proofs),
            "proof": {name: [list(p) for p in proofs[name]] for name in sorted(proofs)}}
    return json.dumps(data, indent=1) + "\n"


def tool_marker_listing(path: Path) -> str | None:
    """The marker of the folder holding ``path`` that lists its name (the file is some output of
    the tool's, which another output must not replace), or None."""
    folder, name = path.parent, path.name
    for marker_name in MARKERS:
        if name == marker_name and os.path.lexists(path):
            return marker_name
        marker = read_marker(folder, marker_name)
        files = marker.get("files") if marker is not None else None
        if marker is not None and (name in listed(marker) or (isinstance(files, list) and name in files)):
            return marker_name
    return None
