"""Every bundled cell's outputs are byte for byte the committed golden ones (tests/golden/).

A change that is meant to change an output refreshes them on purpose (``python -m tests.golden``);
the diff of hashes.json then names each output that changed."""

from __future__ import annotations

import pytest

from tests.golden import FILES, cells, digest, key, load


@pytest.mark.slow
@pytest.mark.parametrize("cell", cells(), ids=lambda c: c.stem)
def test_outputs_are_the_golden_ones(cell, planned):
    want = load()[key(cell)]
    status, out = planned(cell)  # the session's plan of that cell, shared with the other tests
    assert status == want["exit_status"]
    got = digest(out)
    changed = [name for name in FILES if got[name] != want["sha256"][name]]
    assert not changed, (f"{key(cell)}: {', '.join(changed)} differ from tests/golden/hashes.json; "
                         "if that is meant, refresh with: python -m tests.golden")


def test_every_bundled_cell_has_golden_hashes():
    assert sorted(load()) == sorted(key(c) for c in cells())
    assert all(set(entry["sha256"]) == set(FILES) for entry in load().values())
