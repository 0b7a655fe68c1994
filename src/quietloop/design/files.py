"""Reading a scenario file with a ``[design]`` table: the scenario and the validated spec."""

from __future__ import annotations

import tomllib
from os import PathLike
from pathlib import Path

from ..config import PACKAGED_SCENARIOS, scenario_from_dict
from ..errors import ScenarioError, invalid
from ..scenario import Scenario
from .spec import DesignSpec, design_spec_from_dict

__all__ = ["load_design"]


def load_design(path: str | PathLike) -> tuple[Scenario, DesignSpec]:
    """Load a scenario file (or a packaged scenario name) and its ``[design]`` table.

    Parameters
    ----------
    path : path or str
        A TOML file, or the name of a packaged scenario (e.g. ``"tune_paper"``).

    Returns
    -------
    (Scenario, DesignSpec)

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not TOML, has no ``[design]`` table, or either part
        does not validate (the message names the key path).
    """
    p = Path(path)
    if not p.exists() and str(path) in PACKAGED_SCENARIOS:
        p = PACKAGED_SCENARIOS[str(path)]
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(invalid("path", str(path), f"cannot be read ({exc})",
                                    "give a scenario file or a packaged scenario name "
                                    f"among {list(PACKAGED_SCENARIOS)}")) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: is not valid TOML ({exc}). Fix: correct the syntax.") from exc
    if "design" not in data:
        raise ScenarioError(f"{p}: design: required table is missing. Fix: add a [design] table "
                            "(see quietloop.design.spec).")
    design = data.pop("design")
    scenario = scenario_from_dict(data, source=str(p), base_dir=p.parent)
    return scenario, design_spec_from_dict(design, scenario, source=str(p))
