"""Imports go one way: every import in the package, module level or inside a function, points down.

The layers (lowest first) are those of the package layout::

    errors -> systems/validation/discretize -> signals/plant/filters/estimators -> control
    -> simulate -> scenario/config -> analysis/deploy/campaign/design/plots
    -> paper/reproduce/report -> cli -> the package facade (quietloop/__init__)

A module may import its own layer or a lower one.  ``typing.TYPE_CHECKING`` blocks are included:
annotations must not point up either.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import quietloop

ROOT = Path(quietloop.__file__).parent

#: layer of each module or package prefix (longest prefix wins)
LAYERS: dict[str, int] = {
    "quietloop._version": 0,
    "quietloop.errors": 0,
    "quietloop.systems": 1,
    "quietloop.validation": 1,
    "quietloop.discretize": 1,
    "quietloop.expressions": 1,
    "quietloop.signals": 2,
    "quietloop.plant": 2,
    "quietloop.uncertainty": 2,
    "quietloop.filters": 2,
    "quietloop.estimators": 2,
    "quietloop.control": 3,
    "quietloop.simulate": 4,
    "quietloop.scenario": 5,
    "quietloop.config": 5,
    "quietloop.toml_writer": 5,
    "quietloop.analysis": 6,
    "quietloop.deploy": 6,
    "quietloop.campaign": 6,
    "quietloop.design": 6,
    "quietloop.plots": 6,
    "quietloop.paper": 7,
    "quietloop.paper_figures": 7,
    "quietloop.reproduce": 7,
    "quietloop.report": 7,
    "quietloop.cli": 8,
    "quietloop": 9,
}

#: Known upward imports still to be removed, (importer, imported).  Only one: the batch imports
#: the scenario reader and the stability verdict; it moves up to quietloop.campaign.batch on the
#: speed branch, and this entry goes when that merges.
ALLOWED: set[tuple[str, str]] = set()  # no upward import is allowed


def layer(module: str) -> int:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[best]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[str, int]]:
    """Absolute quietloop modules imported anywhere in ``path``, with line numbers."""
    return imports_in(path.read_text(encoding="utf-8"), module_name(path), path.name == "__init__.py")


def imports_in(source: str, name: str, is_package: bool) -> list[tuple[str, int]]:
    """Absolute quietloop modules imported anywhere in ``source`` of module ``name``."""
    package = name if is_package else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.startswith("quietloop")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("quietloop"):
                continue
            for a in node.names:  # "from . import paper" imports the module quietloop.paper
                sub = f"{target}.{a.name}"
                is_module = (ROOT.parent / Path(*sub.split("."))).with_suffix(".py").exists() or (
                    ROOT.parent / Path(*sub.split("."))).is_dir()
                found.append((sub if is_module else target, node.lineno))
    return found


SOURCES = sorted(ROOT.rglob("*.py"))


def test_the_layer_map_covers_every_module():
    for path in SOURCES:
        assert layer(module_name(path)) is not None


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_upward_import(path):
    me = module_name(path)
    upward = [f"line {line}: {me} (layer {layer(me)}) imports {target} (layer {layer(target)})"
              for target, line in imports(path)
              if layer(target) > layer(me) and (me, target) not in ALLOWED]
    assert not upward, "\n".join(upward)


def test_the_allow_list_is_still_needed():
    # an entry that no longer matches an import must be deleted, not kept "just in case"
    actual = {(module_name(p), t) for p in SOURCES for t, _ in imports(p)}
    assert ALLOWED <= actual


def test_the_checker_sees_imports_inside_functions_and_type_checking_blocks():
    source = ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..scenario import Scenario\n"
              "def f():\n    from .. import paper\n    import quietloop.cli\n")
    found = dict(imports_in(source, "quietloop.simulate.engine", False))
    assert found == {"quietloop.scenario": 3, "quietloop.paper": 5, "quietloop.cli": 6}
    assert all(layer(t) > layer("quietloop.simulate.engine") for t in found)
