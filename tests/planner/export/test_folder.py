"""The output-folder rule: ``plan --out DIR`` writes only into a new, empty or previous-output
folder (its .coordmotion marker lists the tool's files); --force keeps every other file; many
plans into one folder at once all succeed and leave one complete output."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

from coordmotion import cli
from coordmotion.planner import export
from coordmotion.planner.export import folder
from tests.helpers import ROOT, tiny_cell_text, without_extra_files

SLOW = ROOT / "tests" / "fixtures" / "good" / "slow_pair.toml"
FILES = {"raw.csv": "1\n", "report.json": "{}\n", "program.csv": "2\n"}


def marker(folder: Path) -> dict:
    return json.loads((folder / export.MARKER).read_text(encoding="utf-8"))


def test_a_new_folder_gets_the_files_and_a_marker_listing_them(tmp_path):
    out = tmp_path / "a" / "run"
    export.write_folder(out, FILES)
    assert sorted(p.name for p in out.iterdir()) == sorted([*FILES, export.MARKER])
    assert marker(out)["files"] == sorted(FILES)
    assert export.foreign_entries(out) == []


def test_an_empty_folder_is_used_and_nothing_is_left_beside_it(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    export.write_folder(out, FILES)
    assert (out / "raw.csv").read_text() == "1\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_previous_output_is_replaced_whole(tmp_path):
    out = tmp_path / "run"
    export.write_folder(out, FILES)
    export.write_folder(out, {"raw.csv": "3\n", "report.json": "{}\n"})  # a no-go: no program
    assert sorted(p.name for p in out.iterdir()) == [export.MARKER, "raw.csv", "report.json"]
    assert (out / "raw.csv").read_text() == "3\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.parametrize("content", ["not json", json.dumps({"tool": "other", "files": []})])
def test_a_folder_with_a_foreign_or_broken_marker_is_not_ours(tmp_path, content):
    out = tmp_path / "run"
    out.mkdir()
    (out / export.MARKER).write_text(content, encoding="utf-8")
    with pytest.raises(export.OutputFolderError, match="not a previous plan output.*--force"):
        export.write_folder(out, FILES)
    assert [p.name for p in out.iterdir()] == [export.MARKER]


def test_a_fifo_as_the_marker_is_not_read_and_not_ours(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    os.mkfifo(out / export.MARKER)  # opened plainly, it would block for ever
    assert export.marked_files(out) is None
    with pytest.raises(export.OutputFolderError, match="not a previous plan output"):
        export.check_output_folder(out)


def test_force_replaces_only_the_tools_files(tmp_path):
    out = tmp_path / "run"
    export.write_folder(out, FILES)
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    (out / "sub").mkdir()
    with pytest.raises(export.OutputFolderError, match="holds files this tool did not write.*notes.txt"):
        export.write_folder(out, FILES)
    export.write_folder(out, {"raw.csv": "4\n", "report.json": "{}\n"}, force=True)
    assert sorted(p.name for p in out.iterdir()) == [export.MARKER, "notes.txt", "raw.csv", "report.json", "sub"]
    assert (out / "notes.txt").read_text() == "mine" and (out / "raw.csv").read_text() == "4\n"
    assert marker(out)["files"] == ["raw.csv", "report.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary left


def test_force_into_a_folder_of_the_users_keeps_it_all(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "cell.toml").write_text("x", encoding="utf-8")
    export.write_folder(out, FILES, force=True)
    assert (out / "cell.toml").read_text() == "x"
    assert sorted(p.name for p in out.iterdir()) == sorted([*FILES, export.MARKER, "cell.toml"])


def test_a_symlink_to_a_previous_output_writes_its_target_and_stays_a_link(tmp_path):
    target = tmp_path / "real"
    export.write_folder(target, FILES)
    link = tmp_path / "link"
    link.symlink_to(target)
    export.write_folder(link, {"raw.csv": "5\n", "report.json": "{}\n"})
    assert link.is_symlink() and (target / "raw.csv").read_text() == "5\n"
    assert not (target / "program.csv").exists()


def test_a_file_that_appears_in_the_previous_output_meanwhile_is_moved_back(tmp_path):
    # The race the lock cannot cover (a user writing while the tool swaps): never deleted.
    out, old = tmp_path / "run", tmp_path / ".old"
    out.mkdir()
    export.write_folder(old, FILES)
    (old / "late.txt").write_text("mine", encoding="utf-8")
    (old / "program.csv").unlink()
    (old / "program.csv").mkdir()  # a folder where our file was: not ours to delete
    export.folder._drop_previous(old, out)
    assert (out / "late.txt").read_text() == "mine"
    assert (out / "program.csv").is_dir()
    assert not old.exists()


def test_the_hidden_names_stay_short_for_a_long_folder_name(tmp_path):
    out = tmp_path / ("o" * 240)
    name = export.partial_name(out, 4194304, "abcdefgh")
    assert len(name) < 60 and name.startswith(".")
    export.write_folder(out, FILES)
    export.write_folder(out, FILES)  # the replace path too
    assert [p.name for p in tmp_path.iterdir()] == [out.name]


def test_output_files_must_be_regular(tmp_path):
    export.check_output_file(tmp_path / "new.xml")  # does not exist: fine
    (tmp_path / "old.xml").write_text("x")
    export.check_output_file(tmp_path / "old.xml")  # a regular file: replaced when written
    os.mkfifo(tmp_path / "fifo")
    for bad, kind in (("/dev/null", "a device"), (tmp_path / "fifo", "a FIFO"), (tmp_path, "a folder")):
        with pytest.raises(export.OutputFolderError, match=f"is {kind}"):
            export.write_file(bad, "x")


def test_plan_refuses_a_foreign_folder_before_any_work(capsys, tmp_path, monkeypatch):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("x")
    import coordmotion.planner.pipeline

    def no_planning(*args, **kwargs):  # the refusal comes first, not after minutes of work
        raise AssertionError("planned although the folder cannot be written")

    monkeypatch.setattr(coordmotion.planner.pipeline, "plan", no_planning)
    assert cli.main(["plan", str(SLOW), "--out", str(out), "--quiet"]) == 2
    assert "--force" in capsys.readouterr().err


def _fork_plans(argv: list[str], cwd: Path, n: int) -> list[tuple[int, str]]:
    """``n`` forked ``cli.main(argv)`` in ``cwd``, started together (they wait on one pipe);
    returns each one's exit status and stderr."""
    go_read, go_write = os.pipe()
    children = []
    for i in range(n):
        err = cwd.parent / f"{cwd.name}.err{i}"
        pid = os.fork()
        if pid == 0:  # the child: never returns into pytest
            code = 99
            try:
                os.close(go_write)
                os.chdir(cwd)
                os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
                os.dup2(os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), 2)
                sys.stdout, sys.stderr = open(os.devnull, "w"), open(2, "w", closefd=False)
                os.read(go_read, 1)  # returns at EOF: when the parent closes its end
                folder.extra_files = lambda plan: {}
                code = cli.main(argv)
                sys.stderr.flush()
            finally:
                os._exit(code)
        children.append((pid, err))
    os.close(go_read)
    os.close(go_write)  # all start
    out = []
    for pid, err in children:
        _, status = os.waitpid(pid, 0)
        out.append((os.waitstatus_to_exitcode(status), err.read_text(encoding="utf-8", errors="replace")))
        err.unlink()
    return out


#: Rounds of 8 concurrent plans: 20 in the suite; CONCURRENT_ROUNDS=50 for the measurement.
ROUNDS = int(os.environ.get("CONCURRENT_ROUNDS", 20))


@pytest.mark.slow
def test_eight_concurrent_plans_into_one_folder_all_succeed(tmp_path):
    # 8 plans of a tiny cell (about 10 ms of planning each, forked so that no interpreter starts)
    # into one folder at once, ROUNDS times; without the AS programs and plots: the race is in
    # the folder's check before the work and in write_folder after it
    cell = tmp_path / "tiny.toml"
    cell.write_text(tiny_cell_text(dt=0.01, max_duration=2.0), encoding="utf-8")
    cwd = tmp_path / "work"
    cwd.mkdir()
    with without_extra_files():  # once here: the children, forked, start with everything imported
        assert cli.main(["plan", str(cell), "--out", str(tmp_path / "warm"), "--quiet"]) == 0
    for round_ in range(ROUNDS):
        results = _fork_plans(["plan", str(cell), "--out", "run", "--quiet"], cwd, 8)
        assert all(code == 0 for code, _ in results), (round_, results)
        out = cwd / "run"
        listed = marker(out)["files"]
        assert sorted(p.name for p in out.iterdir()) == sorted([*listed, export.MARKER])  # one complete output
        assert export.marked_files(out) == listed == ["program.csv", "raw.csv", "report.json"]
        assert json.loads((out / "report.json").read_text())["verdict"] == "go"
        assert [p.name for p in cwd.iterdir()] == ["run"]  # no partial, old or lock file left


def test_a_marker_of_an_earlier_version_proves_nothing(tmp_path):
    # format 1 listed the names only: its files cannot be told from a user's of the same name
    out = tmp_path / "run"
    out.mkdir()
    (out / "report.json").write_text("mine", encoding="utf-8")
    (out / export.MARKER).write_text(json.dumps({"tool": "coordmotion plan output", "files": ["report.json"]}),
                                     encoding="utf-8")
    with pytest.raises(export.OutputFolderError, match="marker of an earlier version") as refused:
        export.write_folder(out, FILES)
    assert "--force" not in str(refused.value)  # it would not help: --force replaces only proven files
    with pytest.raises(export.OutputFolderError, match="report.json is not one"):
        export.write_folder(out, FILES, force=True)
    assert (out / "report.json").read_text() == "mine"


def test_a_killed_writers_half_file_goes_with_the_next_write_of_that_file(tmp_path):
    target = tmp_path / "cells.xml"
    dead = tmp_path / export.partial_name(target, 4194305, "x1")  # no process has that id
    alive = tmp_path / export.partial_name(target, os.getpid(), "x2")
    other = tmp_path / export.partial_name(tmp_path / "other.xml", 4194305, "x3")
    for path in (dead, alive, other):
        path.write_text("half", encoding="utf-8")
    export.write_file(target, "<testsuites/>\n")
    assert not dead.exists() and alive.exists() and other.exists()
    assert target.read_text() == "<testsuites/>\n"


def test_paths_apart_and_the_same(tmp_path):
    from coordmotion.planner.export.paths import Named, check_apart

    (tmp_path / "a.toml").write_text("a")
    (tmp_path / "b.toml").write_text("a")  # the same bytes are not the same file
    (tmp_path / "dir").symlink_to(tmp_path)
    check_apart([Named("--junit", tmp_path / "b.toml"), Named("--out's x", tmp_path / "new.xml")],
                [Named("the cell", tmp_path / "a.toml")], streams=False)
    for alias in (tmp_path / "dir" / "a.toml", tmp_path / "sub" / ".." / "a.toml"):
        with pytest.raises(export.OutputFolderError, match="--junit is the cell"):
            check_apart([Named("--junit", alias)], [Named("the cell", tmp_path / "a.toml")], streams=False)
    with pytest.raises(export.OutputFolderError, match="is also --junit"):  # a missing file twice
        check_apart([Named("--out's x", tmp_path / "n.xml"), Named("--junit", tmp_path / "dir" / "n.xml")], [],
                    streams=False)
