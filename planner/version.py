"""The tool's version, written into the files it generates (the AS programs' first comment).

pyproject.toml's ``[project] version`` is the same string; tests/test_version.py fails when the
two differ.
"""

VERSION = "0.1.0"
