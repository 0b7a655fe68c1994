"""The declared versions: the minimums tested are the ranges' lower bounds, the lock lies inside.

``make test-min`` installs ``ci/minimum-versions.txt`` and runs the suite, so every lower bound of
pyproject.toml is one that works; ``make test`` installs under ``requirements-dev.lock``.  These
tests keep the three files in step.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _pins(path: Path) -> dict[str, Version]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = re.split(r"==", line)
            out[canonicalize_name(name)] = Version(version)
    return out


def _direct() -> list[Requirement]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [Requirement(r) for r in data["project"]["dependencies"]]


def _lower(req: Requirement) -> Version:
    lows = [Version(s.version) for s in req.specifier if s.operator == ">="]
    assert len(lows) == 1, f"{req}: give exactly one lower bound"
    return lows[0]


def test_the_minimums_are_the_lower_bounds_of_every_direct_dependency():
    mins = _pins(ROOT / "ci" / "minimum-versions.txt")
    for req in _direct():
        name = canonicalize_name(req.name)
        assert name in mins, f"{req.name} has no line in ci/minimum-versions.txt"
        low = _lower(req)
        # the minimum tested is the bound itself, or its first release (1.11 -> 1.11.0, or
        # 1.11.1 where 1.11.0 was withdrawn: then the bound says 1.11.1)
        assert mins[name] == low, f"{req.name}: tested {mins[name]}, declared >= {low}"
    assert len(mins) == len(_direct())


def test_the_lock_pins_every_direct_dependency_inside_its_range():
    lock = _pins(ROOT / "requirements-dev.lock")
    for req in _direct():
        name = canonicalize_name(req.name)
        assert name in lock, f"{req.name} is not in requirements-dev.lock"
        assert req.specifier.contains(lock[name]), f"{req.name}: locked {lock[name]}, allowed {req}"
