"""Reading a scenario file with a ``[design]`` table: the scenario and the validated spec."""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

from .._scenario import PACKAGED_SCENARIOS, Scenario, Table, dump_scenario_toml, read_toml, scenario_from_dict
from ._spec import DesignSpec, design_spec_from_dict

__all__ = ["design_table", "load_design", "tuned_toml"]


def _read(path: str | PathLike) -> tuple[Path, dict[str, Any]]:
    p = Path(path)
    if not p.exists() and str(path) in PACKAGED_SCENARIOS:
        p = PACKAGED_SCENARIOS[str(path)]
    data = read_toml(p, "give a scenario file or a packaged scenario name among "
                     f"{list(PACKAGED_SCENARIOS)}", shown=str(path), syntax_fix="correct the syntax")
    if "design" not in data:
        raise Table(data, "", str(p)).missing("design", "add a [design] table (see "
                                              "quietloop.tuning._spec)", what="table", located=False)
    return p, data


def design_table(path: str | PathLike) -> dict[str, Any]:
    """The ``[design]`` table of a scenario file as written (not validated).

    Parameters
    ----------
    path : path or str
        As in :func:`load_design`.

    Returns
    -------
    dict

    Raises
    ------
    ScenarioError
        As :func:`load_design` for a file that cannot be read or has no ``[design]``.
    """
    return _read(path)[1]["design"]


def tuned_toml(tuned: Scenario, design: Mapping[str, Any]) -> str:
    """The tuned scenario as TOML, with the ``[design]`` table it was tuned for.

    The file reads back with :func:`load_design` and tunes again from the tuned design (the
    factor bounds of ``D`` and of the observer gains are relative to it).

    Parameters
    ----------
    tuned : Scenario
        The tuned scenario.
    design : mapping
        The raw ``[design]`` table (:func:`design_table`).

    Returns
    -------
    str
    """
    import tomli_w

    return dump_scenario_toml(tuned) + "\n" + tomli_w.dumps({"design": dict(design)})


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
    p, data = _read(path)
    design = data.pop("design")
    scenario = scenario_from_dict(data, source=str(p), base_dir=p.parent)
    return scenario, design_spec_from_dict(design, scenario, source=str(p))
