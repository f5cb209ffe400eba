"""The only writer: a plan's output folder, whole or not at all, and the files in it.

:mod:`~planner.export.folder` writes (atomic folder, marker, single files);
:mod:`~planner.export.csv` the CSV programs and their reader; :mod:`~planner.export.kawasaki`
the AS programs, checked by :mod:`~planner.export.as_parse`; :mod:`~planner.export.plots` the
figures. Everything but :mod:`~planner.export.folder` returns text or bytes. The files and
their formats are docs/cell-format.md's "Output" section.
"""

from coordmotion.planner.export.csv import CSV_COLUMNS, MAX_CSV_ROW_BYTES, csv_text, read_program_csv
from coordmotion.planner.export.folder import (MARKER, OutputFolderError, check_output_file, check_output_folder, extra_files,
                                   foreign_entries, marked_files, partial_name, plan_files, write_file,
                                   write_folder, write_plan)

__all__ = ["CSV_COLUMNS", "MARKER", "MAX_CSV_ROW_BYTES", "OutputFolderError", "check_output_file",
           "check_output_folder", "csv_text", "extra_files", "foreign_entries", "marked_files", "partial_name",
           "plan_files", "read_program_csv", "write_file", "write_folder", "write_plan"]
