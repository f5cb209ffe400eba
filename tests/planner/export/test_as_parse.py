"""planner.export.as_parse: the reader and checker of the AS subset this tool writes, on hand-written files."""

from __future__ import annotations


import numpy as np
import pytest

from coordmotion.planner.export import as_parse

GOOD = """.PROGRAM cell_a1234567()
  ; Generated for cell 'x', robot A (zd130s); wrapped
  ; header: at most JT1 0.0100, JT2 0.0200, JT3 0.0030, JT4 0.0400 deg; TCP 0.250 mm; object length 0.125 mm.
  SIGNAL -2  ; done off
  SIGNAL -1
  TOOL TRANS(0.000, 0.000, 250.000, 0.000, 0.000, 0.000)
  CP ON
  ACCURACY 1 ALWAYS
  SPEED 10 ALWAYS
  JMOVE #PPOINT(10.0000, 20.0000, -30.0000, 40.0000, 0, 0)  ; approach
  BREAK
  SIGNAL 1
  SWAIT 1001
  SPEED 0.5000 S
  JMOVE #PPOINT(11.0000, 20.5000, -30.0000, 41.0000, 0, 0)
  SPEED 0.2500 S
  JMOVE #PPOINT(12.0000, 21.0000, -30.0000, 42.0000, 0, 0)
  BREAK
  SIGNAL 2
.END
"""
RANGES = {"A": (np.array([-180.0, -45.0, -100.0, -360.0]), np.array([180.0, 95.0, 30.0, 360.0]))}


def test_reads_what_is_written():
    (p,) = as_parse.parse(GOOD, "a.as")
    assert p.name == "cell_a1234567" and p.robot == "A" and p.line == 1
    assert p.tool == (0.0, 0.0, 250.0, 0.0, 0.0, 0.0)
    assert [s for s, _ in p.signals] == [-2, -1, 1, 2] and [w for w, _ in p.waits] == [1001]
    t, q = p.via_table()
    np.testing.assert_allclose(t, [0.0, 0.5, 0.75])  # untimed approach at 0, then the sums
    np.testing.assert_allclose(q[:, 0], [10.0, 11.0, 12.0])
    joints, tcp, obj = p.departure  # across a wrapped comment line
    np.testing.assert_allclose(joints, [0.01, 0.02, 0.003, 0.04])
    assert (tcp, obj) == (0.25, 0.125)
    assert as_parse.check([p], RANGES) == []


@pytest.mark.parametrize("text, expected", [
    (GOOD.replace(".END\n", ""), "program 'cell_a1234567' (line 1) has no .END"),
    (".END\n", "line 1: expected '.PROGRAM name()'"),
    (GOOD.replace("  BREAK\n  SIGNAL 2", "  .PROGRAM x()\n  SIGNAL 2"), "line 18: .PROGRAM inside program"),
    (GOOD.replace("CP ON", "CP OFF"), "line 7: not an instruction this tool writes: 'CP OFF'"),
    (GOOD.replace("SWAIT 1001", "SWAIT 1001, 1002"), "line 13: not an instruction"),
    (GOOD.replace("0, 0)  ; approach", "0)  ; approach"), "line 10: not an instruction"),
    (GOOD.replace("; done off", "; d\u00f6ne"), "line 4: expected printable ASCII"),
])
def test_rejects_what_it_does_not_write(text, expected):
    with pytest.raises(as_parse.AsError) as exc:
        as_parse.parse(text, "a.as")
    assert str(exc.value).startswith("a.as: ") and expected in str(exc.value)


def test_check_finds_each_problem():
    bad = (GOOD.replace("SIGNAL 1\n", "SIGNAL 1001\n").replace("SWAIT 1001", "SWAIT 7")
           .replace("41.0000, 0, 0", "41.0000, 0, 5").replace("21.0000, -30.0000", "21.0000, 31.0000"))
    programs = as_parse.parse(bad + GOOD, "both.as")
    problems = as_parse.check(programs, RANGES)
    assert any("line 21: program name 'cell_a1234567' also in both.as line 1" in m for m in problems)
    assert any("line 12: SIGNAL 1001: expected an output from 1 to 512" in m for m in problems)
    assert any("line 13: SWAIT 7: expected an input from 1001 to 1512" in m for m in problems)
    assert any("line 15: JT5, JT6 of a four-axis robot: expected 0, got 0, 5" in m for m in problems)
    assert any("line 17: JT3 = 31 deg: expected robot A's range -100 .. 30 deg" in m for m in problems)
    assert len(problems) == 5
    long = as_parse.parse(GOOD.replace("cell_a1234567", "cell_abcdefghijk"), "x.as")
    assert any("at most 15 characters" in m for m in as_parse.check(long))


def test_command_exit_statuses(tmp_path, capsys):
    good, dup, odd = tmp_path / "a.as", tmp_path / "dup.as", tmp_path / "odd.as"
    good.write_text(GOOD, encoding="ascii")
    dup.write_text(GOOD, encoding="ascii")
    odd.write_bytes(GOOD.encode("ascii").replace(b"done off", b"d\xc3\xb6ne"))
    assert as_parse.main([str(good)]) == 0
    assert "ok: 1 programs in 1 files" in capsys.readouterr().out
    assert as_parse.main([str(good), str(dup)]) == 1
    assert "also in" in capsys.readouterr().out
    assert as_parse.main([str(odd)]) == 2
    assert "not ASCII text" in capsys.readouterr().err
    assert as_parse.main([str(tmp_path / "missing.as")]) == 2
    assert as_parse.main([str(good), "--cell", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
