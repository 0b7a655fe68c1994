"""Reading a scenario file with a ``[design]`` table: the scenario and the validated spec."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from .._scenario import Scenario
from .._scenario_file import PACKAGED_SCENARIOS, scenario_from_dict
from .._schema import Table, read_toml
from ._spec import DesignSpec, design_spec_from_dict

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
    data = read_toml(p, "give a scenario file or a packaged scenario name among "
                     f"{list(PACKAGED_SCENARIOS)}", shown=str(path), syntax_fix="correct the syntax")
    if "design" not in data:
        raise Table(data, "", str(p)).missing("design", "add a [design] table (see "
                                              "quietloop.tuning._spec)", what="table", located=False)
    design = data.pop("design")
    scenario = scenario_from_dict(data, source=str(p), base_dir=p.parent)
    return scenario, design_spec_from_dict(design, scenario, source=str(p))
