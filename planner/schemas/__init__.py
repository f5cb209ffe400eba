"""The published JSON Schemas (report.schema.json, cell.schema.json) and the generator of the
cell schema from the loader's own key table (cell_schema.py)."""

from pathlib import Path

#: The folder of the schema files, shipped as package data.
SCHEMA_DIR = Path(__file__).resolve().parent

#: The version of ``verify --json``'s object (verify.schema.json).
VERIFY_SCHEMA_ID = "coordmotion.verify/1"
#: The version of a sweep file's data model (sweep.schema.json).
SWEEP_SCHEMA_ID = "coordmotion.sweep-file/1"
