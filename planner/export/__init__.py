"""The only writer: a plan's output folder, whole or not at all, and the files in it.

:mod:`~planner.export.folder` writes the atomic folder and :mod:`~planner.export.files` each
file, under the path rules of
:mod:`~planner.export.paths` (no output aliases an input) and the marker of
:mod:`~planner.export.marker` (which files are the tool's, proven by size and sha256);
:mod:`~planner.export.csv` the CSV programs and their reader; :mod:`~planner.export.kawasaki`
the AS programs, checked by :mod:`~planner.export.as_parse`; :mod:`~planner.export.plots` the
figures. Everything but those two writers returns text or bytes. The files and
their formats are docs/cell-format.md's "Output" section.
"""

from coordmotion.planner.export.csv import CSV_COLUMNS, MAX_CSV_ROW_BYTES, csv_text, read_program_csv
from coordmotion.planner.export.files import check_output_file, partial_name, write_atomic, write_file
from coordmotion.planner.export.folder import (MARKER, PLAN_NAMES, OutputFolderError, check_output_folder, extra_files,
                                   foreign_entries, marked_files, plan_files, write_folder, write_plan)
from coordmotion.planner.export.paths import Named, check_apart

__all__ = ["CSV_COLUMNS", "MARKER", "MAX_CSV_ROW_BYTES", "Named", "OutputFolderError", "PLAN_NAMES", "check_apart",
           "check_output_file",
           "check_output_folder", "csv_text", "extra_files", "foreign_entries", "marked_files", "partial_name",
           "plan_files", "read_program_csv", "write_atomic", "write_file", "write_folder", "write_plan"]
