"""``make docs`` builds: the Sphinx + numpydoc API reference, with warnings as errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.mark.slow
def test_the_api_reference_builds_without_warnings(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html",
                           str(DOCS), str(tmp_path / "html")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-4000:]
    page = (tmp_path / "html" / "api.html").read_text(encoding="utf-8")
    # the verdict, the simulator and the scenario are documented, with numpydoc's sections
    for name in ("loop_stability", "SimulationResult", "Scenario", "Parameters"):
        assert name in page
