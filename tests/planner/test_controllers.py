"""planner.controllers: the [controllers] table, tool and payload keys, validated key by key."""

from __future__ import annotations

import pytest

from coordmotion.planner.cell import CellError, parse_controllers, parse_payload, parse_tool
from coordmotion.planner.controllers import DEFAULT_HANDSHAKE, Handshake
from tests.helpers import ROOT

GOOD = {"ready_out": 5, "ready_in": 1005, "done_out": 6}


def test_no_table_is_the_placeholder_for_both():
    c = parse_controllers(None, "cell.toml")
    assert c.placeholder == ("A", "B")
    assert c.handshakes == {"A": DEFAULT_HANDSHAKE, "B": DEFAULT_HANDSHAKE}
    # The placeholder itself must be valid: outputs from 1, inputs from 1001, ready != done.
    assert DEFAULT_HANDSHAKE.ready_out >= 1 and DEFAULT_HANDSHAKE.ready_in >= 1001
    assert DEFAULT_HANDSHAKE.ready_out != DEFAULT_HANDSHAKE.done_out


def test_one_robot_set_the_other_placeholder():
    c = parse_controllers({"B": dict(GOOD)}, "cell.toml")
    assert c.handshakes["B"] == Handshake(5, 1005, 6)
    assert c.placeholder == ("A",)


def test_range_ends_are_accepted():
    c = parse_controllers({"A": {"ready_out": 1, "ready_in": 1512, "done_out": 512}}, "c.toml")
    assert c.handshakes["A"] == Handshake(1, 1512, 512)


@pytest.mark.parametrize("key, value, expected", [
    ("ready_out", 0, "controllers.A.ready_out: expected an integer output signal number from 1 to 512"),
    ("ready_out", 513, "controllers.A.ready_out: expected an integer output"),
    ("ready_out", 1001, "controllers.A.ready_out: expected an integer output"),  # an input number
    ("ready_in", 1, "controllers.A.ready_in: expected an integer input signal number from 1001 to 1512"),
    ("ready_in", 2001, "controllers.A.ready_in: expected an integer input"),  # an internal signal
    ("done_out", 2.0, "got float (2.0)"),
    ("done_out", True, "got a boolean (true)"),
    ("ready_in", "1001", "got a string ('1001')"),
])
def test_bad_signal_numbers(key, value, expected):
    with pytest.raises(CellError) as exc:
        parse_controllers({"A": {**GOOD, key: value}}, "cells/x.toml")
    assert str(exc.value).startswith("cells/x.toml: controllers.A.")
    assert expected in str(exc.value)


@pytest.mark.parametrize("raw, expected", [
    ({"A": {"ready_ot": 1, "ready_in": 1001, "done_out": 2}}, "controllers.A.ready_ot: unknown key; did you mean 'ready_out'?"),
    ({"A": {"ready_out": 1, "done_out": 2}}, "controllers.A.ready_in: missing; expected an integer input"),
    ({"C": dict(GOOD)}, "controllers.C: unknown robot; expected A or B"),
    ({"A": {"ready_out": 3, "ready_in": 1001, "done_out": 3}}, "controllers.A.done_out: expected an output other than ready_out (3)"),
    ({"A": [1, 1001, 2]}, "controllers.A: expected a table"),
    ([1, 2], "controllers: expected a table"),
    ({"A": {**GOOD, "bad\nkey": 1}}, 'controllers.A."bad\\nkey": unknown key'),
])
def test_bad_tables(raw, expected):
    with pytest.raises(CellError) as exc:
        parse_controllers(raw, "c.toml")
    assert expected in str(exc.value)
    assert "\n" not in str(exc.value)  # one line


def test_tool():
    assert parse_tool(None, "c.toml", "robots.A.tool") is None
    assert parse_tool([1, 2, 3.5, 90, 0, 0], "c.toml", "robots.A.tool").trans == (1.0, 2.0, 3.5, 90.0, 0.0, 0.0)
    for raw, expected in (([1, 2, 3], "got 3 values"), ("x", "got a string"),
                          ([1, 2, 3, 4, 5, float("nan")], "robots.A.tool[5]: expected a finite number"),
                          ([1, 2, 3, 4, 5, True], "robots.A.tool[5]: expected a number, got a boolean")):
        with pytest.raises(CellError, match="^c.toml: robots.A.tool") as exc:
            parse_tool(raw, "c.toml", "robots.A.tool")
        assert expected in str(exc.value)


def test_payload():
    assert parse_payload(None, "c.toml", "robots.B.payload") is None
    p = parse_payload({"mass": 40, "centre_of_gravity": [0, 0, 150.5]}, "c.toml", "robots.B.payload")
    assert p.mass_kg == 40.0 and p.centre_of_gravity_mm == (0.0, 0.0, 150.5)
    assert parse_payload({"mass": 1.5}, "c.toml", "robots.B.payload").centre_of_gravity_mm == (0.0, 0.0, 0.0)
    for raw, expected in (({"mass": 0}, "robots.B.payload.mass: expected a number > 0 kg"),
                          ({}, "robots.B.payload.mass: missing"),
                          ({"mass": 1, "centre_of_gravity": [1, 2]}, "centre_of_gravity: expected a list of 3 numbers"),
                          ({"mass": 1, "cog": [1, 2, 3]}, "robots.B.payload.cog: unknown key"),
                          ({"mass": "heavy"}, "robots.B.payload.mass: expected a number")):
        with pytest.raises(CellError) as exc:
            parse_payload(raw, "c.toml", "robots.B.payload")
        assert str(exc.value).startswith("c.toml: ") and expected in str(exc.value)


# -- the keys in a cell file, through the loader -----------------------------------------

PAPER_TEXT = (ROOT / "cells" / "paper_table2.toml").read_text(encoding="utf-8")
CELL_KEYS = """
[controllers.A]
ready_out = 5
ready_in = 1005
done_out = 6
"""


def _load(tmp_path, text):
    from coordmotion.planner.cell import load_cell

    path = tmp_path / "cell.toml"
    path.write_text(text, encoding="utf-8")
    return load_cell(path)


def test_cell_file_keys_reach_the_cell(tmp_path):
    text = PAPER_TEXT.replace("[robots.B]\n", "[robots.B]\ntool = [0.0, 0.0, 250.0, 0.0, 0.0, 0.0]\n", 1)
    text = text.replace("[robots.A]\n", "[robots.A.payload]\nmass = 60.0\ncentre_of_gravity = [0.0, 0.0, 120.0]\n\n[robots.A]\n", 1)
    cell = _load(tmp_path, text + CELL_KEYS)
    assert cell.controllers.handshakes["A"] == Handshake(5, 1005, 6)
    assert cell.controllers.placeholder == ("B",)
    assert cell.robots["B"].tool == parse_tool([0.0, 0.0, 250.0, 0.0, 0.0, 0.0], "x", "k")
    assert cell.robots["A"].payload.mass_kg == 60.0 and cell.robots["B"].payload is None
    plain = _load(tmp_path, PAPER_TEXT)
    assert plain.controllers.placeholder == ("A", "B") and plain.robots["A"].tool is None


def test_bad_cell_file_keys_name_the_key_path(tmp_path):
    with pytest.raises(CellError, match=r"cell\.toml: controllers\.A\.ready_in: .*1001"):
        _load(tmp_path, PAPER_TEXT + CELL_KEYS.replace("1005", "7"))
    bad_tool = PAPER_TEXT.replace("[robots.B]\n", "[robots.B]\ntool = [1.0, 2.0]\n", 1)
    with pytest.raises(CellError, match=r"robots\.B\.tool: expected a list of 6 numbers"):
        _load(tmp_path, bad_tool)
