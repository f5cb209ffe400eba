"""JUnit XML for CI: one test case per cell, a no-go a failure with its reasons as the message.

(docs/cell-format.md, "check --junit"); the failure's text is the people's report of
:mod:`planner.report.text`. XML 1.0 cannot hold every character a cell name or path may have:
those are written as their Python escapes.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from coordmotion.planner.cell import shown_path, shown_text
from coordmotion.planner.report.json import error_dict, to_dict
from coordmotion.planner.report.text import to_text


@dataclass(frozen=True)
class CheckedCell:
    """One cell file of a ``check`` batch: its plan, or the message of its input error, and the
    wall time (s) its check took (reading, validating and planning)."""

    path: str
    seconds: float
    plan: object | None = None  # planner.pipeline.Plan
    error: str | None = None
    error_type: str = "input error"  # or "worker died" (check --workers: no verdict, not the cell's fault)


def junit_name(path) -> tuple[str, str]:
    """(name, classname) of a cell file's test case: its path relative to the working directory
    (two files with the same cell name do not collide) and its folder written with dots, as CI
    systems group classnames into packages; a file outside the working directory keeps its
    absolute path."""
    absolute = Path(os.path.abspath(os.fsdecode(path)))
    try:
        relative = absolute.relative_to(Path.cwd())
    except ValueError:
        relative = absolute
    folder = [part for part in relative.parent.parts if part not in ("/", "\\")]
    classname = ".".join(folder) if folder else (Path.cwd().name or "cells")
    return shown_path(relative.as_posix()), shown_text(classname, limit=4096)


def _binding_text(report: dict) -> str | None:
    """The report's final.binding as one line ("B.jt2.acceleration 41%, pace 33%"), None when absent."""
    binding = (report.get("final") or {}).get("binding")
    if not binding:
        return None
    parts = []
    for b in binding:
        what = b["kind"] if b.get("robot") is None else f"{b['robot']}.jt{b['joint']}.{b['kind']}"
        parts.append(f"{what} {100 * b['share']:.0f}%")
    return ", ".join(parts)


def to_junit(cases: list[CheckedCell]) -> str:
    """JUnit XML (testsuites > testsuite > testcase): one test case per cell file; a no-go is a
    <failure> with its reasons, an invalid cell an <error> with its message; each case carries
    its duration, verdict and binding limits as <properties>."""
    failures = sum(c.plan is not None and not c.plan.go for c in cases)
    errors = sum(c.plan is None for c in cases)
    total = sum(c.seconds for c in cases)
    head = f'tests="{len(cases)}" failures="{failures}" errors="{errors}" time="{total:.3f}"'
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuites name="coordmotion check" {head}>',
           f'  <testsuite name="feasibility" {head} skipped="0">']
    for c in cases:
        name, classname = junit_name(c.path)
        out.append(f'    <testcase classname={quoteattr(_xml_chars(classname))} name={quoteattr(_xml_chars(name))} '
                   f'time="{c.seconds:.3f}">')
        report = to_dict(c.plan) if c.plan is not None else error_dict(c.path, c.error or "")
        props = [("verdict", report["verdict"])]
        if report["duration_s"] is not None:
            props.append(("duration_s", f"{report['duration_s']:.3f}"))
        binding = _binding_text(report)
        if binding is not None:
            props.append(("binding", binding))
        out.append("      <properties>")
        out += [f"        <property name={quoteattr(k)} value={quoteattr(_xml_chars(v))}/>" for k, v in props]
        out.append("      </properties>")
        if c.plan is None:
            message = _xml_chars(c.error or "input error")
            out.append(f'      <error type={quoteattr(c.error_type)} message={quoteattr(message)}>{escape(message)}</error>')
        elif not c.plan.go:
            message = _xml_chars("; ".join(c.plan.reasons) or "no-go")
            out.append(f'      <failure type="no-go" message={quoteattr(message)}>'
                       f'{escape(_xml_chars(to_text(c.plan)))}</failure>')
        else:
            out.append(f"      <system-out>{escape(_xml_chars(to_text(c.plan)))}</system-out>")
        out.append("    </testcase>")
    out += ["  </testsuite>", "</testsuites>"]
    return "\n".join(out) + "\n"


#: Characters XML 1.0 cannot hold at all, not even as &#...; references: the C0 controls but
#: tab, newline and carriage return, lone surrogates (undecodable bytes of a path) and U+FFFE/F.
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def _xml_chars(text: str) -> str:
    """``text`` with every character XML cannot carry written as its Python escape (\\x07)."""
    return _NOT_XML.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


