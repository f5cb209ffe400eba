"""The output-folder rule: ``plan --out DIR`` writes only into a new, empty or previous-output
folder (its .coordmotion marker lists the tool's files); --force keeps every other file; many
plans into one folder at once all succeed and leave one complete output."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from coordmotion import cli
from coordmotion.planner import export
from tests.helpers import CLI_WITHOUT_EXTRA_FILES, ROOT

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


@pytest.mark.slow
def test_eight_concurrent_plans_into_one_folder_all_succeed(tmp_path):
    # eight processes writing one folder at once; without the AS programs and plots (about 1 CPU
    # s each): the race is in write_folder, which the plots only come before
    command = [*CLI_WITHOUT_EXTRA_FILES, "plan", str(SLOW), "--out", "run", "--no-repair", "--quiet"]
    runs = [subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            for _ in range(8)]
    results = [(p.wait(timeout=120), p.stderr.read().decode()) for p in runs]
    for p in runs:
        p.stderr.close()
    assert all(code == 0 for code, _ in results), results
    out = tmp_path / "run"
    listed = marker(out)["files"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*listed, export.MARKER])  # one complete output
    assert "program.csv" in listed and json.loads((out / "report.json").read_text())["verdict"] == "go"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no partial, old or lock file left
