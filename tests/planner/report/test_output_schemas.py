"""The schemas of the files a user or a script reads besides report.json (docs/schemas.md):
``verify --json`` (verify.schema.json), the sweep file (sweep.schema.json), and the report's
``columns``, the units of program.csv and raw.csv.

The verified programs are slow_pair's (tests/fixtures/good: a 4 s go with the raw generator
alone) written as a program CSV, and the same CSV cut to its first half (its goals not reached:
a no-go).
"""

from __future__ import annotations

import io
import json
import tomllib
from contextlib import redirect_stderr, redirect_stdout

import pytest

from coordmotion import cli
from coordmotion.planner.schemas import SCHEMA_DIR, SWEEP_SCHEMA_ID, VERIFY_SCHEMA_ID
from tests.helpers import CELLS_DIR, ROOT

SLOW = ROOT / "tests" / "fixtures" / "good" / "slow_pair.toml"
jsonschema = pytest.importorskip("jsonschema")


def schema(name: str) -> dict:
    return json.loads((SCHEMA_DIR / name).read_text(encoding="utf-8"))


def run(*argv) -> tuple[int, str]:
    out = io.StringIO()
    with redirect_stdout(out), redirect_stderr(io.StringIO()):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue()


@pytest.fixture(scope="module")
def slow_program(tmp_path_factory):
    """(the whole program CSV, its first half) of slow_pair, planned without repair."""
    from coordmotion.planner import load_cell, plan
    from coordmotion.planner.export import csv_text

    folder = tmp_path_factory.mktemp("verify")
    text = csv_text(plan(load_cell(SLOW), repair=False).program)
    whole, half = folder / "program.csv", folder / "half.csv"
    whole.write_text(text, encoding="utf-8")
    lines = text.splitlines(keepends=True)
    half.write_text("".join(lines[: len(lines) // 2]), encoding="utf-8")
    return whole, half


def test_verify_json_carries_its_schema_id_and_meets_the_schema(slow_program, tmp_path):
    validator = jsonschema.Draft202012Validator(schema("verify.schema.json"))
    whole, half = slow_program
    code, out = run("verify", SLOW, whole, "--json")
    go = json.loads(out)
    assert code == 0 and go["schema"] == VERIFY_SCHEMA_ID == "coordmotion.verify/1" and go["verdict"] == "go"
    code, out = run("verify", SLOW, half, "--json")
    no_go = json.loads(out)
    assert code == 1 and no_go["verdict"] == "no-go" and no_go["reasons"]
    (tmp_path / "bad.csv").write_text("t,x\n", encoding="utf-8")
    code, out = run("verify", SLOW, tmp_path / "bad.csv", "--json")
    error = json.loads(out)
    assert code == 2 and error["verdict"] == "error" and error["schema"] == VERIFY_SCHEMA_ID
    for data in (go, no_go, error):
        validator.validate(data)
    # not a yes-machine: a go with a violation, a missing schema id, an unknown verdict
    assert not validator.is_valid({**go, "violations": no_go["violations"] or [{}]})
    assert not validator.is_valid({k: v for k, v in go.items() if k != "schema"})
    assert not validator.is_valid({**go, "verdict": "maybe"})


def test_verify_schema_shares_the_reports_definitions():
    """A violation and the peaks mean the same in both schemas: the same definitions, word for word."""
    verify, report = schema("verify.schema.json")["$defs"], schema("report.schema.json")["$defs"]
    for name in ("violation", "peaks", "robot_peaks", "four_numbers", "number", "nonnegative", "robot_name", "texts"):
        assert verify[name] == report[name], name


def test_verify_help_says_what_json_prints():
    out = io.StringIO()
    with redirect_stdout(out), pytest.raises(SystemExit):
        cli.main(["verify", "--help"])
    assert "--json" in out.getvalue() and "coordmotion.verify/1" in out.getvalue()


def test_the_bundled_sweep_names_its_schema_and_meets_it():
    validator = jsonschema.Draft7Validator(schema("sweep.schema.json"))
    jsonschema.Draft7Validator.check_schema(schema("sweep.schema.json"))
    assert SWEEP_SCHEMA_ID == "coordmotion.sweep-file/1"
    sweeps = sorted((CELLS_DIR / "sweeps").glob("*.toml"))
    assert sweeps
    for path in sweeps:
        first = path.read_text(encoding="utf-8").splitlines()[0]
        assert first.startswith("#:schema ")
        assert (path.parent / first.removeprefix("#:schema ")).resolve() == SCHEMA_DIR / "sweep.schema.json"
        validator.validate(tomllib.loads(path.read_text(encoding="utf-8")))


@pytest.mark.parametrize("axis", [
    "from = 0\nto = 1\nsteps = 1",
    "from = 0\nto = 1\nsteps = 2.5",
    "from = 0\nto = 1\nsteps = true",
    "from = 0\nto = 1",
    "values = []",
    "values = [1, 1]",
    "values = [1, 'x']",
    "values = [1]\nsteps = 3",
    "value = [1]",
])
def test_the_sweep_schema_refuses_what_the_loader_refuses(axis, tmp_path):
    from coordmotion.planner.cell import CellError
    from coordmotion.planner.sweep.spec import load_sweep

    text = f'cell = "base.toml"\n[[axis]]\nkey = "robots.B.speed"\n{axis}\n'
    assert not jsonschema.Draft7Validator(schema("sweep.schema.json")).is_valid(tomllib.loads(text))
    (tmp_path / "base.toml").write_bytes((CELLS_DIR / "paper_table2.toml").read_bytes())
    (tmp_path / "sweep.toml").write_text(text, encoding="utf-8")
    with pytest.raises(CellError):
        load_sweep(tmp_path / "sweep.toml")


def test_the_sweep_schema_bounds_are_the_loaders():
    from coordmotion.planner.sweep.spec import MAX_POINTS

    steps = schema("sweep.schema.json")["properties"]["axis"]["items"]["properties"]["steps"]
    assert (steps["minimum"], steps["maximum"]) == (2, MAX_POINTS)


#: The contract's columns (docs/cell-format.md, 5) and their units, written out by hand.
CONTRACT_UNITS = {"t": "s", **{f"{r}.jt{j}": "deg" for r in "AB" for j in range(1, 5)},
                  **{f"{r}.{a}": "mm" for r in "AB" for a in "xyz"}, "A.gamma": "deg", "B.gamma": "deg"}


def test_the_reports_columns_name_the_csv_header_in_order_with_units(slow_program):
    from coordmotion.planner import load_cell, plan, to_dict

    whole, _ = slow_program
    header = whole.read_text(encoding="utf-8").splitlines()[0].split(",")
    columns = to_dict(plan(load_cell(SLOW), repair=False))["columns"]
    assert [c["name"] for c in columns] == header
    assert header == ["t", "A.jt1", "A.jt2", "A.jt3", "A.jt4", "B.jt1", "B.jt2", "B.jt3", "B.jt4",
                      "A.x", "A.y", "A.z", "A.gamma", "B.x", "B.y", "B.z", "B.gamma"]
    assert {c["name"]: c["unit"] for c in columns} == CONTRACT_UNITS
    assert [c["description"] for c in columns if c["name"] in ("A.x", "B.x")] == [
        "TCP A x in task frame ZA", "TCP B x in task frame ZB"]
