"""``make docs`` builds (Sphinx + numpydoc + MyST, warnings as errors): the overview (the README),
the user guide (``docs/guide``) and the API reference, where every public name is.

"Public" is the ``__all__`` of ``quietloop`` and of its subpackages; each name must be reachable
as an attribute (``import quietloop as ql`` then ``ql.<sub>.<name>``) and documented: in the
built reference's inventory under the package that exports it, or, for a name the top level
re-exports from a subpackage, under that subpackage.
"""

from __future__ import annotations

import importlib
import inspect
import posixpath
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")

import quietloop as ql

DOCS = Path(__file__).resolve().parents[1] / "docs"
SUBPACKAGES = ("analysis", "app", "campaign", "cli", "deploy", "designer", "estimators", "simulation",
               "tuning")
PUBLIC = ("quietloop", *(f"quietloop.{s}" for s in SUBPACKAGES))


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("docs") / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html",
                           str(DOCS), str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


def _inventory(html: Path) -> set[str]:
    from sphinx.util.inventory import InventoryFile

    with (html / "objects.inv").open("rb") as f:
        inv = InventoryFile.load(f, "", posixpath.join)
    return {name for entries in inv.values() for name in entries}


def public_names() -> list[tuple[str, str]]:
    """``(package, name)`` for every name of every public ``__all__``."""
    return [(pkg, name) for pkg in PUBLIC for name in importlib.import_module(pkg).__all__]


@pytest.mark.slow
def test_the_api_reference_builds_without_warnings(built):
    page = (built / "api.html").read_text(encoding="utf-8")
    # the verdict, the simulator and the scenario are documented, with numpydoc's sections
    for name in ("loop_stability", "SimulationResult", "Scenario", "Parameters"):
        assert name in page


@pytest.mark.slow
def test_the_user_guide_and_the_overview_are_built(built):
    """Every page of docs/guide (MyST Markdown) and the README (the overview page) are in the
    site, with the README's links to the guide and the figures of both."""
    pages = sorted((DOCS / "guide").glob("*.md"))
    assert len(pages) >= 10
    for page in pages:
        assert (built / "guide" / f"{page.stem}.html").exists(), page.name
    overview = (built / "overview.html").read_text(encoding="utf-8")
    assert "What the reproduction finds" in overview and 'href="guide/tuning.html"' in overview
    images = {p.name for p in (built / "_images").iterdir()}
    assert {"fig1.png", "certificate.png", "tune_pareto.png", "error_vs_time.png"} <= images


def test_every_public_name_is_reachable_from_the_package():
    unreachable = []
    for pkg, name in public_names():
        obj = ql
        for part in [*pkg.split(".")[1:], name]:
            obj = getattr(obj, part, None)
        if obj is None and name != "__version__":
            unreachable.append(f"{pkg}.{name}")
    assert not unreachable, unreachable
    # the checks of the issue that asked for this layout
    assert ql.robust_stability_margin and ql.tune and ql.worst_case_gain and ql.paper.table1_scenarios


def test_the_public_packages_are_the_only_public_modules():
    """Every module under src/quietloop outside the public ``__init__``s is private (``_name``)."""
    root = Path(ql.__file__).parent
    public = []
    for path in root.rglob("*.py"):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            if any(part.startswith("_") for part in parts[:-1]):
                continue  # a private package (the core's, analysis's groups): its face is internal
            assert ".".join(("quietloop", *parts[:-1])).rstrip(".") in PUBLIC, path
        elif not parts[-1].startswith("_"):
            public.append(str(path.relative_to(root)))
    assert not public, f"public implementation modules (rename them _name.py): {public}"


@pytest.mark.slow
def test_every_public_name_is_documented(built):
    documented = _inventory(built)
    missing = []
    for pkg, name in public_names():
        obj = getattr(importlib.import_module(pkg), name)
        if inspect.ismodule(obj):
            ok = obj.__name__ in documented
        else:
            # documented under this package, or (a re-export) under a subpackage that exports it
            homes = [pkg] + [f"quietloop.{s}" for s in SUBPACKAGES
                             if getattr(importlib.import_module(f"quietloop.{s}"), name, None) is obj]
            ok = any(f"{home}.{name}" in documented for home in homes)
        if not ok:
            missing.append(f"{pkg}.{name}")
    assert not missing, f"public names missing from the API reference (docs/api.rst): {missing}"


def test_the_documentation_check_can_fail(built):
    # a name that is public nowhere is not in the inventory, and a private module is not either
    documented = _inventory(built)
    assert "quietloop.simulation.run_task" not in documented
    assert "quietloop.analysis._certificate._argument" not in documented
