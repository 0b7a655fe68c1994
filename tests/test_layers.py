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

#: every module of the package by layer, lowest first: a module listed nowhere fails
#: test_the_layer_map_covers_every_module (no prefix rule assigns it a layer silently)
MODULES: dict[int, tuple[str, ...]] = {
    0: ("_version", "errors"),
    1: ("systems", "validation", "discretize", "expressions"),
    2: ("signals", "plant", "uncertainty", "filters",
        "estimators", "estimators.base", "estimators.delayed_differences", "estimators.high_gain",
        "estimators.low_power"),
    3: ("control",),
    4: ("simulate", "simulate.accuracy", "simulate.arguments", "simulate.engine", "simulate.events",
        "simulate.grid", "simulate.kernel", "simulate.reference", "simulate.result", "simulate.split",
        "simulate.split_batch"),
    5: ("scenario", "config", "toml_writer"),
    6: ("analysis", "analysis.argument", "analysis.certificate", "analysis.certificate_plot",
        "analysis.certified_gain", "analysis.certified_margins", "analysis.exclusion",
        "analysis.family", "analysis.frequency", "analysis.noise",
        "analysis.polynomial", "analysis.progress", "analysis.quasipoly",
        "analysis.robust", "analysis.roots", "analysis.stability", "analysis.valueset",
        "analysis.worst_gain",
        "deploy", "deploy.cli", "deploy.codegen", "deploy.controller", "deploy.design",
        "deploy.native", "deploy.sampled",
        "campaign", "campaign.batch", "campaign.cli", "campaign.executors", "campaign.files",
        "campaign.point", "campaign.runner", "campaign.spec", "campaign.store", "campaign.summary",
        "design", "design.cli", "design.files", "design.objective", "design.optimise",
        "design.pareto", "design.report", "design.result", "design.space", "design.spec",
        "design.timedomain", "design.tune",
        "plots"),
    7: ("paper", "paper_figures", "reproduce", "report"),
    8: ("cli",),
    9: ("",),  # the package facade, quietloop/__init__
}

LAYERS: dict[str, int] = {}
for _level, _names in MODULES.items():
    for _name in _names:
        _full = f"quietloop.{_name}" if _name else "quietloop"
        assert _full not in LAYERS, f"{_full} is listed in two layers of MODULES"
        LAYERS[_full] = _level

#: Known upward imports still to be removed, (importer, imported); none is allowed today.
ALLOWED: set[tuple[str, str]] = set()


def layer(module: str) -> int:
    """The layer of ``module``, exactly as MODULES lists it (a package's layer is not inherited)."""
    if module not in LAYERS:
        package = module.rsplit(".", 1)[0]
        hint = (f"the layer of its package {package} is {LAYERS[package]}"
                if package in LAYERS and package != "quietloop" else "see the layers in README 'Layout'")
        raise AssertionError(
            f"{module} has no layer. Fix: add {module.removeprefix('quietloop.')!r} to MODULES in "
            f"tests/test_layers.py, at the layer it belongs to ({hint}), and to README 'Layout' "
            "if it starts a new part of the package.")
    return LAYERS[module]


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
    modules = {module_name(path) for path in SOURCES}
    missing = sorted(modules - set(LAYERS))
    assert not missing, "\n".join(_missing_message(m) for m in missing)
    # and lists nothing that is not there (a module removed or renamed takes its line with it)
    stale = sorted(set(LAYERS) - modules)
    assert not stale, f"MODULES in tests/test_layers.py lists {stale}, which do not exist. Fix: delete them."


def _missing_message(module: str) -> str:
    try:
        layer(module)
    except AssertionError as exc:
        return str(exc)
    raise AssertionError(f"{module} is missing from LAYERS, yet layer() found it")


def test_a_module_without_a_layer_is_refused_by_name():
    with pytest.raises(AssertionError, match=r"quietloop\.analysis\.brand_new has no layer\. "
                                             r"Fix: add 'analysis\.brand_new' to MODULES.*"
                                             r"its package quietloop\.analysis is 6"):
        layer("quietloop.analysis.brand_new")
    with pytest.raises(AssertionError, match=r"quietloop\.brand_new has no layer"):
        layer("quietloop.brand_new")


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
