"""The import contracts of pyproject's ``[tool.importlinter]`` hold, and they can fail.

``make test`` runs ``lint-imports`` itself; here the same contracts are checked through
import-linter's API, and once on a copy of the package with an upward import and a cycle
planted, which must break both.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

import quietloop

REPO = Path(__file__).resolve().parents[1]
PACKAGE = Path(quietloop.__file__).parent


def _lint(config_dir: Path, src: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with ``config_dir``'s pyproject, the package found on ``src``."""
    env = {"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import "
                           "lint_imports_command; sys.exit(lint_imports_command())",
                           "--no-cache"], cwd=config_dir, env=env, capture_output=True, text=True)


def test_the_package_keeps_its_import_contracts():
    proc = _lint(REPO, PACKAGE.parent)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "3 kept, 0 broken" in proc.stdout


def test_the_contracts_catch_an_upward_import_and_a_cycle(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(PACKAGE, src / "quietloop", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    shutil.copytree(REPO / "ci", tmp_path / "ci", ignore=shutil.ignore_patterns("__pycache__"))
    # upward: the simulator imports the scenario-file layer, as the batch once did
    grid = src / "quietloop" / "simulation" / "_grid.py"
    grid.write_text(grid.read_text() + "\n\ndef _f():\n    from .._scenario import load_scenario\n")
    # upward to the top: the designer imports the command line (which serves the page)
    compute = src / "quietloop" / "designer" / "_compute.py"
    compute.write_text(compute.read_text() + "\n\ndef _h():\n    from ..cli._output import EXIT_OK\n")
    # around a face: the tuner takes a name from inside the analysis package
    table = src / "quietloop" / "tuning" / "_table.py"
    table.write_text(table.read_text() + "\n\ndef _k():\n    from ..analysis._certificate._certificate "
                     "import Verdict\n")
    # a cycle inside one package, as the engine and the stacked engine had
    stack = src / "quietloop" / "simulation" / "_stack.py"
    stack.write_text(stack.read_text() + "\n\ndef _g():\n    from ._engine import simulate\n")
    proc = _lint(tmp_path, src)
    assert proc.returncode != 0
    assert "Layers import downward only BROKEN" in proc.stdout
    assert "No import cycles among the modules of any package BROKEN" in proc.stdout
    assert "quietloop.simulation._grid -> quietloop._scenario" in proc.stdout
    assert "Packages import each other only through their faces BROKEN" in proc.stdout
    assert ("quietloop.tuning._table imports quietloop.analysis._certificate._certificate"
            in " ".join(proc.stdout.split()))
    assert "quietloop.designer._compute -> quietloop.cli._output" in proc.stdout
    assert "No cycles are allowed in quietloop.simulation." in proc.stdout
    assert "._stack -> ._engine" in proc.stdout
