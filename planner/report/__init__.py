"""The report of a plan: JSON (report.json), text for people, JUnit XML for CI, the reasons.

Every function takes values (a :class:`~planner.types.Plan`, a cell, violations) and returns
text or data; nothing here runs a stage or writes a file. The contract: docs/cell-format.md,
"report.json".
"""

from coordmotion.planner.report.json import SCHEMA_ID, error_dict, json_ready, peaks, report_warnings, to_dict
from coordmotion.planner.report.junit import CheckedCell, junit_name, to_junit
from coordmotion.planner.report.reasons import reason_text, reasons_for, warnings_for
from coordmotion.planner.report.text import binding_text, to_text

__all__ = ["SCHEMA_ID", "CheckedCell", "binding_text", "error_dict", "json_ready", "junit_name", "peaks",
           "reason_text", "reasons_for", "report_warnings", "to_dict", "to_junit", "to_text", "warnings_for"]
