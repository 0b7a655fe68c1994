"""Campaign files: what to sweep, how many samples, which seed, how to chunk.

A campaign file is TOML with one ``[campaign]`` table (every key below is the
complete list of allowed keys; anything else is an error)::

    [campaign]
    name = "fig1_box"             # optional (default: the file's stem); letters, digits, _ - .
    description = "..."           # optional
    scenario = "fig1"             # a packaged scenario name, or
    # scenario_file = "s.toml"    # a scenario file, relative to this file's folder
    samples = 1000                # points drawn uniformly in the box (per grid point), >= 1
    seed = 0                      # seed of the draw (numpy default_rng), >= 0
    chunk_size = 100              # points per chunk (unit of work, of storage, of resume)
    late_window = [10, 20]        # optional: window of the sup |z|, sup |e| (default: last half)
    t_final = 20.0                # optional: override the scenario's horizon
    dt = 2.5e-4                   # optional: override the scenario's step
    save_every = 1                # optional: keep every n-th grid point (memory vs. accuracy)
    keep_trajectories = false     # optional: store z^(i), e^(i), u of every point

    [campaign.box]                # optional: intervals to sample, added to / overriding
    q3 = [-1.0, 0.1]              # the scenario's [box] or the ranges of its [parameters]
                                  # (default: the scenario's box)

    [campaign.grid]               # optional: design / signal values, cartesian product
    "signals.w.frequencies" = [[400.0], [500.0], [600.0]]   # dotted key into the scenario
    "controller.estimator.h" = [0.04, 0.05]                  # file schema; list of values

The points are the cartesian product of the grid values (first key varies
slowest) with the ``samples`` box points ``box.sample(samples, seed)`` (the
same draw for every grid point).  Point ``i`` is grid point ``i // samples``
and box sample ``i % samples``; chunk ``c`` is the index range
``[c * chunk_size, (c + 1) * chunk_size)``.

Every problem raises :class:`~quietloop._errors.ScenarioError` naming the key
(``campaign.samples``, ``campaign.grid."signals.w.frequencies"``, ...), the
value and the fix.
"""

from __future__ import annotations

from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

from .._scenario import PACKAGED_SCENARIOS, Table, load_scenario, packaged_files, read_toml
from ._spec import Campaign

__all__ = ["PACKAGED_CAMPAIGNS", "campaign_from_dict", "load_campaign"]

_KEYS = ("name", "description", "scenario", "scenario_file", "samples", "seed", "chunk_size",
         "late_window", "t_final", "dt", "save_every", "keep_trajectories", "grid", "box")


def campaign_from_dict(data: Mapping[str, Any], source: str = "<dict>", *,
                       base_dir: str | PathLike | None = None, default_name: str = "campaign"
                       ) -> Campaign:
    """Build a :class:`Campaign` from a parsed campaign file (see the module docstring).

    Parameters
    ----------
    data : mapping
        The parsed campaign file.
    source : str, optional
        Where ``data`` comes from; starts every error message.
    base_dir : path, optional
        Folder against which relative paths in the file are resolved.
    default_name : str, optional
        Name of the campaign when the file gives none.

    Raises
    ------
    ScenarioError
        For an unknown, missing or mistyped key; the message names it.
    """
    top = Table(data, "", source, base_dir)
    unknown_top = top.unknown(("campaign",))
    if unknown_top:
        k = unknown_top[0]
        raise top.invalid(str(k), data[k], "is not a key of a campaign file",
                          "put every setting in the [campaign] table")
    table = data.get("campaign")
    if not isinstance(table, Mapping):
        raise top.missing("campaign", 'add a [campaign] table with scenario = "fig1" (or '
                          "scenario_file) and samples", what="table", located=False)
    t = top.at("campaign", table)
    t.only(_KEYS)
    has_name, has_file = "scenario" in table, "scenario_file" in table
    if has_name == has_file:
        raise t.invalid("scenario", table.get("scenario", table.get("scenario_file")),
                        "exactly one of scenario and scenario_file must be given",
                        f'write scenario = one of {list(PACKAGED_SCENARIOS)}, or scenario_file = '
                        '"path.toml" (relative to the campaign file)')
    types = {"name": str, "description": str, "scenario": str, "scenario_file": str,
             "grid": Mapping, "box": Mapping, "keep_trajectories": bool}
    for key, kind in types.items():
        if key in table and not isinstance(table[key], kind):
            raise t.invalid(key, table[key], f"has the wrong type, expected "
                            f"{'a table' if kind is Mapping else kind.__name__}",
                            "see the campaign file format in quietloop.campaign._file")
    if has_name:
        scn_name = table["scenario"]
        if scn_name not in PACKAGED_SCENARIOS:
            raise t.invalid("scenario", scn_name, "is not a packaged scenario",
                            f"use one of {list(PACKAGED_SCENARIOS)}, or scenario_file = \"path.toml\"")
        scenario = load_scenario(PACKAGED_SCENARIOS[scn_name])
    else:
        path = t.resolve(table["scenario_file"])
        if not path.is_file():
            raise t.invalid("scenario_file", table["scenario_file"], f"does not exist ({path})",
                            "give a scenario TOML path relative to the campaign file's folder")
        scenario = load_scenario(path)
    if "samples" not in table and (scenario.box is not None or table.get("box")):
        raise t.missing("samples", "add samples = 1000 (box points per grid point)")
    kwargs = {k: table[k] for k in ("samples", "seed", "chunk_size", "late_window", "t_final",
                                    "dt", "save_every", "keep_trajectories",
                                    "grid", "box", "description") if k in table}
    return Campaign.build(scenario, name=table.get("name", default_name), source=source, **kwargs)


#: Campaign files shipped with the package: name -> file.
PACKAGED_CAMPAIGNS: dict[str, Path] = packaged_files("campaign")


def load_campaign(path: str | PathLike) -> Campaign:
    """Read and validate a campaign file (or a packaged campaign by name, e.g. ``"fig1"``).

    Parameters
    ----------
    path : path
        A campaign TOML file, or the name of a packaged campaign.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not TOML, or breaks the format.
    """
    p = Path(path)
    if not p.exists() and str(path) in PACKAGED_CAMPAIGNS:
        p = PACKAGED_CAMPAIGNS[str(path)]
    data = read_toml(p, f"give the path of a campaign TOML file, or one of {list(PACKAGED_CAMPAIGNS)}")
    return campaign_from_dict(data, source=str(p), base_dir=p.parent, default_name=p.stem)
