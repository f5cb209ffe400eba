"""The report of a plan: JSON (report.json), text for people, JUnit XML for CI, the reasons.

The one place causes become words (docs/cell-format.md, "report.json"): every function takes
values (a :class:`~planner.types.Plan`, a :class:`~planner.verify.Verification`, a cell,
violations) and returns text or data; nothing here runs a stage or writes a file.
"""

from coordmotion.planner.report.json import (SCHEMA_ID, error_dict, json_ready, peaks, report_warnings, to_dict,
                                             verification_dict)
from coordmotion.planner.report.junit import CheckedCell, junit_name, to_junit
from coordmotion.planner.report.reasons import (plan_reasons, reason_text, repair_reason, verification_reasons,
                                                warnings_for)
from coordmotion.planner.report.text import binding_text, to_text, verification_text

__all__ = ["SCHEMA_ID", "CheckedCell", "binding_text", "error_dict", "json_ready", "junit_name", "peaks",
           "plan_reasons", "reason_text", "repair_reason", "report_warnings", "to_dict", "to_junit", "to_text",
           "verification_dict", "verification_reasons", "verification_text", "warnings_for"]
