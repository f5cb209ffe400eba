"""The wheel installs one import namespace, ``coordmotion``, and lives beside any other distribution.

Built from a copy of this checkout, installed into a fresh virtual environment next to the index's
``limits`` (rate limiting, a popular distribution whose import name the checkout's folder shares)
and a ``planner`` distribution (the index's ``planner`` 0.5.1 does not install on Python 3: its
setup.py is Python 2; a minimal distribution of that name and import name stands in for it, built
here). Both theirs and ours import and work; uninstalling either leaves the other whole.

The fresh environment gets coordmotion's own dependencies (numpy, casadi, ...) through a ``.pth``
line naming this interpreter's site-packages, so the test downloads only ``limits`` and what it needs.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

from tests.helpers import PAPER_CELL

pytestmark = pytest.mark.slow

#: What the wheel may install at its top level: its package and its metadata, nothing else.
TOP_LEVEL = {"coordmotion", "coordmotion-0.1.0.dist-info"}


def _run(*args, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([*map(str, args)], capture_output=True, text=True, timeout=300, **kw)
    assert proc.returncode == 0, f"{args}\n{proc.stdout}\n{proc.stderr}"
    return proc


def _pip(venv: Path, *args) -> subprocess.CompletedProcess:
    """This interpreter's pip acting on ``venv`` (made without a pip of its own: its ensurepip
    was most of the fixture's CPU)."""
    return _run(sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "--disable-pip-version-check",
                "-q", *args)


def _standin_planner(where: Path) -> Path:
    """A distribution named ``planner`` whose import name is ``planner``: the shape of the index's one."""
    (where / "planner").mkdir(parents=True)
    (where / "planner" / "__init__.py").write_text("def best_first(start):\n    return [start, 'goal']\n")
    (where / "pyproject.toml").write_text(textwrap.dedent("""\
        [build-system]
        requires = ["setuptools>=68"]
        build-backend = "setuptools.build_meta"
        [project]
        name = "planner"
        version = "0.5.1"
        [tool.setuptools]
        packages = ["planner"]
        """))
    return where


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> tuple[Path, Path]:
    """(a fresh venv with limits, the stand-in planner and coordmotion installed, our wheel)."""
    tmp = tmp_path_factory.mktemp("venv")
    wheels = tmp / "wheels"
    _run(sys.executable, "-m", "pip", "--disable-pip-version-check", "-q", "wheel", "--no-deps",
         "-w", wheels, _standin_planner(tmp / "planner-src"))
    env = tmp / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", env)
    site = Path(_run(env / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])")
                .stdout.strip())
    (site / "zz_outer_dependencies.pth").write_text(f"{_dependencies(tmp / 'deps')}\n")
    _pip(env, "install", "limits", next(wheels.glob("planner-*.whl")))
    _pip(env, "install", "--no-deps", wheel)
    return env, wheels


def _dependencies(deps: Path) -> Path:
    """coordmotion's dependencies, from this interpreter: a folder of links to its installed
    modules, without their metadata (pip then sees none of them installed) and without any
    coordmotion, limits or planner (only the fresh venv's own may be found)."""
    deps.mkdir()
    skip = ("coordmotion", "limits", "planner", "pip", "setuptools", "pkg_resources", "_distutils_hack")
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        name = entry.name
        if name.endswith((".dist-info", ".egg-info", ".pth", ".egg-link")) or name.split(".")[0] in skip:
            continue
        (deps / name).symlink_to(entry)
    return deps


def _python(env: Path, code: str) -> str:
    return _run(env / "bin" / "python", "-c", textwrap.dedent(code), cwd=env).stdout


THEIRS = """
    import limits, planner
    item = limits.parse("10/second")          # the rate-limiting distribution's own API
    assert item.amount == 10, item
    assert planner.best_first("s") == ["s", "goal"]
    print(limits.__file__, planner.__file__)
"""
OURS = """
    import coordmotion, coordmotion.cli, coordmotion.limits.kinematics, coordmotion.planner.pipeline
    from coordmotion import planner as ours
    cell = ours.load_cell(%r)
    assert cell.name == "paper-table2", cell.name
    print(coordmotion.__file__)
"""


def test_the_wheel_installs_only_the_coordmotion_namespace(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == TOP_LEVEL
    assert "coordmotion/cli.py" in names and "coordmotion/planner/pipeline.py" in names
    assert "coordmotion/limits/kinematics.py" in names and "coordmotion/planner/schemas/cell.schema.json" in names


def test_theirs_and_ours_import_and_work_side_by_side(venv):
    env, _ = venv
    where = _python(env, THEIRS).split()
    assert all(w.startswith(str(env)) for w in where), where  # theirs, from the fresh venv
    assert _python(env, OURS % str(PAPER_CELL)).strip().startswith(str(env))
    # the installed console command, outside the checkout: --version, an example cell, its check
    command = env / "bin" / "coordmotion"
    assert _run(command, "--version", cwd=env).stdout.startswith("coordmotion ")
    _run(command, "example", "paper_table2", "--out", "mine", cwd=env)
    proc = subprocess.run([command, "check", "mine/paper_table2.toml", "--quiet"],
                          capture_output=True, text=True, timeout=300, cwd=env)
    assert proc.returncode == 0 and proc.stdout.startswith("GO  paper-table2"), proc.stdout + proc.stderr


def test_uninstalling_either_leaves_the_other_whole(venv, wheel):
    env, wheels = venv
    try:
        _pip(env, "uninstall", "-y", "limits", "planner")
        assert _python(env, OURS % str(PAPER_CELL)).strip().startswith(str(env))
        _pip(env, "install", "limits", next(wheels.glob("planner-*.whl")))
        _pip(env, "uninstall", "-y", "coordmotion")
        _python(env, THEIRS)
        assert not (Path(_python(env, "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
                    / "coordmotion").exists()
    finally:  # as the fixture made it, for any test after this one
        _pip(env, "install", "--no-deps", "--force-reinstall", wheel)
