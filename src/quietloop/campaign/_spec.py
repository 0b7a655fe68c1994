"""The campaign model: points, chunks and the validated :class:`Campaign`.

The points are the cartesian product of the grid values (first key varies
slowest) with the ``samples`` box points ``box.sample(samples, seed)`` (the
same draw for every grid point).  Point ``i`` is grid point ``i // samples``
and box sample ``i % samples``; chunk ``c`` is the index range
``[c * chunk_size, (c + 1) * chunk_size)``.  The file format is described in
:mod:`quietloop.campaign._file`.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from .._errors import ParameterError, ScenarioError, invalid
from .._scenario import (
    Scenario,
    Table,
    flatten,
    is_integer,
    is_name,
    is_number,
    scenario_from_dict,
    scenario_to_dict,
)

__all__ = ["Campaign", "Chunk", "Point", "PointOptions", "apply_overrides"]


def _freeze(v: Any) -> Any:
    """Lists -> tuples, dicts -> sorted item tuples wrapped in a marker (hashable, immutable)."""
    if isinstance(v, Mapping):
        return _FrozenTable(tuple((str(k), _freeze(x)) for k, x in v.items()))
    if isinstance(v, list | tuple):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v: Any) -> Any:
    """Inverse of :func:`_freeze`: plain JSON-able lists and dicts."""
    if isinstance(v, _FrozenTable):
        return {k: _thaw(x) for k, x in v.items}
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


@dataclass(frozen=True)
class _FrozenTable:
    """A frozen TOML table inside a grid value (hashable; not a reader, see quietloop._scenario._table)."""

    items: tuple[tuple[str, Any], ...]


def _canonical_json(data: Any) -> str:
    """Compact JSON; key order is kept (the order of the box is the order of the draw)."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False)


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of a scenario dict with dotted keys set, e.g. ``{"controller.estimator.h": 0.04}``.

    Parameters
    ----------
    data : mapping
        A scenario dict of the file schema.
    overrides : mapping
        Dotted key -> value.

    Missing intermediate tables are created (the scenario validation then
    says what else they need); an intermediate key that holds a value, not a
    table, is an error.

    Raises
    ------
    ScenarioError
        If a key path runs through a non-table value.
    """
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = key.split(".")
        node = out
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                where = ".".join(parts[: depth + 1])
                raise ScenarioError(invalid(
                    f"campaign.grid.{json.dumps(key)}", _thaw(value),
                    f"runs through {where!r}, which holds the value {child!r}, not a table",
                    "point the dotted key at a value inside a table of the scenario schema"))
            node = child
        node[parts[-1]] = _thaw(value)
    return out


@dataclass(frozen=True)
class PointOptions:
    """How each point is simulated and summarised (the same for every point).

    Attributes
    ----------
    late_window : (float, float) or None
        Window of the sups; None: the last half of the horizon.
    save_every : int
        Keep every n-th integration point (1: all; larger saves memory but
        the sups then miss peaks between saved points).
    keep_trajectories : bool
        Return ``z^(i)``, ``e^(i)`` and ``u`` of the run (compressed).
    """

    late_window: tuple[float, float] | None = None
    save_every: int = 1
    keep_trajectories: bool = False


@dataclass(frozen=True)
class Point:
    """One point of a campaign: a grid point and a box sample, with a stable index.

    Attributes
    ----------
    index : int
        Position in the campaign, ``grid_index * samples + sample``.
    grid_index : int
        Which grid combination.
    grid : tuple of (str, value)
        Dotted scenario keys and their values at this point (frozen).
    box : tuple of (str, float)
        Box coefficients and their values at this point.
    """

    index: int
    grid_index: int
    grid: tuple[tuple[str, Any], ...]
    box: tuple[tuple[str, float], ...]

    def grid_overrides(self) -> dict[str, Any]:
        """``{dotted key: JSON-able value}``."""
        return {k: _thaw(v) for k, v in self.grid}


@dataclass(frozen=True)
class Chunk:
    """Index range ``[start, stop)`` of chunk ``id``."""

    id: int
    start: int
    stop: int

    @property
    def size(self) -> int:
        """Number of points."""
        return self.stop - self.start


@dataclass(frozen=True)
class Campaign:
    """A validated campaign: scenario, box, grid, samples, seed and chunking.

    Build it with :meth:`build` (Python) or :func:`load_campaign` (file).

    Attributes
    ----------
    name : str
    scenario_json : str
        Canonical JSON of the scenario dict (file schema), with the campaign's
        ``t_final``, ``dt`` and box already applied; see :attr:`scenario`.
    samples, seed, chunk_size : int
    grid : tuple of (str, tuple of values)
        Dotted keys and their candidate values, in order (frozen).
    options : PointOptions
    description, source : str
        Free text; where it came from (neither is part of the identity).
    """

    name: str
    scenario_json: str
    samples: int
    seed: int
    chunk_size: int
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    options: PointOptions = field(default_factory=PointOptions)
    description: str = field(default="", compare=False)
    source: str = field(default="<dict>", compare=False)

    # ------------------------------------------------------------ building
    @classmethod
    def build(
        cls,
        scenario: Scenario | Mapping[str, Any],
        *,
        samples: int = 1,
        seed: int = 0,
        chunk_size: int = 100,
        grid: Mapping[str, Sequence[Any]] | None = None,
        box: Mapping[str, Sequence[float]] | None = None,
        late_window: Sequence[float] | None = None,
        t_final: float | None = None,
        dt: float | None = None,
        save_every: int = 1,
        keep_trajectories: bool = False,
        name: str | None = None,
        description: str = "",
        source: str = "<campaign>",
    ) -> Campaign:
        """Validate the pieces of a campaign and assemble it.

        Parameters
        ----------
        scenario : Scenario or mapping
            The base scenario (or its dict of the file schema).
        samples : int
            Box points per grid point, >= 1 (must be 1 when there is no box).
        seed : int
            Seed of the box draw, >= 0.
        chunk_size : int
            Points per chunk, >= 1.
        grid : mapping of dotted key to list of values, optional
            Values of scenario entries to sweep (cartesian product).
        box : mapping of name to (lower, upper), optional
            Intervals added to / overriding the scenario's box.
        late_window : (float, float), optional
            Window of the sups (default: last half of the horizon).
        t_final, dt : float, optional
            Override the scenario's horizon and step.
        save_every, keep_trajectories
            See :class:`PointOptions`.
        name, description : str, optional
        source : str, optional
            Starts every error message.

        Returns
        -------
        Campaign

        Raises
        ------
        ScenarioError
            For any invalid value; the message names the ``campaign.`` key.
        """
        keys = Table({}, "campaign", source)  # the messages name campaign.<key>
        bad = keys.invalid
        base = scenario_to_dict(scenario) if isinstance(scenario, Scenario) else dict(scenario)
        name = base.get("name", "campaign") if name is None else name
        if not is_name(name):
            raise bad("name", name, "must be an identifier of letters, digits, '_', '-', '.'",
                      'write e.g. name = "fig1_box"')
        for key, value in (("samples", samples), ("chunk_size", chunk_size),
                           ("save_every", save_every)):
            keys.integer(key, value, 1, f"write e.g. {key} = 100" if key != "save_every"
                         else "write e.g. save_every = 1", numpy=True)
        keys.integer("seed", seed, 0, "write e.g. seed = 0", numpy=True)
        for key, value in (("t_final", t_final), ("dt", dt)):
            if value is not None and not (is_number(value, finite=True, numpy=True) and value > 0):
                raise bad(key, value, "must be a finite number > 0 (seconds)",
                          f"write e.g. {key} = {20.0 if key == 't_final' else 1e-4}")
        if t_final is not None:
            base["t_final"] = float(t_final)
        if dt is not None:
            base["dt"] = float(dt)
        base_scn = _validated(base, source, "scenario")
        merged = dict(base.get("box") or {})
        params = {name: dict(entry) for name, entry in (base.get("parameters") or {}).items()}
        coefficients = list(base_scn.plant.coefficients)
        for pname, interval in (box or {}).items():
            if pname not in coefficients and pname not in params:
                raise bad(f"box.{pname}", interval, "is neither a coefficient of the scenario's "
                          "plant nor one of its [parameters]",
                          f"use names among {coefficients + list(params)}")
            if not (isinstance(interval, Sequence) and len(interval) == 2
                    and all(is_number(v, finite=True, numpy=True) for v in interval)
                    and interval[0] <= interval[1]):
                raise bad(f"box.{pname}", interval, "is not a finite interval [lower, upper] with "
                          "lower <= upper", f"write e.g. {pname} = [-1.0, 0.1]")
            if pname in params:  # a physical parameter: its range is sampled
                params[pname]["range"] = [float(interval[0]), float(interval[1])]
            else:
                merged[str(pname)] = [float(interval[0]), float(interval[1])]
        if params:
            base["parameters"] = params
        if merged:
            base["box"] = merged
        else:
            base.pop("box", None)
        validated = _validated(base, source, "box")
        canonical = scenario_to_dict(validated)
        if validated.box is None and samples != 1:
            raise bad("samples", samples, "must be 1: the scenario has no box to sample",
                      "add a [campaign.box] table, or set samples = 1 for a pure grid sweep")
        frozen_grid = _check_grid(grid or {}, bad)
        window = None
        if late_window is not None:
            if not (isinstance(late_window, Sequence) and len(late_window) == 2
                    and all(is_number(v, finite=True, numpy=True) for v in late_window)
                    and 0 <= late_window[0] < late_window[1]):
                raise bad("late_window", late_window, "is not a window [start, stop] with "
                          "0 <= start < stop", "write e.g. late_window = [10.0, 20.0]")
            window = (float(late_window[0]), float(late_window[1]))
        options = PointOptions(late_window=window, save_every=int(save_every),
                               keep_trajectories=bool(keep_trajectories))
        out = cls(name=name, scenario_json=_canonical_json(canonical), samples=int(samples),
                  seed=int(seed), chunk_size=int(chunk_size), grid=frozen_grid, options=options,
                  description=description, source=source)
        out._check_variants(bad)
        return out

    def _check_variants(self, bad: Any) -> None:
        """Every grid combination must give a valid scenario, the same relative degree, and
        a late window inside its horizon."""
        gamma = self.base_scenario.plant.gamma
        for g in range(self.n_grid):
            overrides = dict(self.grid_point(g))
            try:
                scn = _validated(apply_overrides(self.scenario, overrides), self.source, "grid")
            except ScenarioError as exc:
                label = {k: _thaw(v) for k, v in overrides.items()}
                raise ScenarioError(f"{self.source}: campaign.grid: the grid point {label} gives "
                                    f"an invalid scenario: {exc}") from exc
            if scn.plant.gamma != gamma:
                raise bad("grid", {k: _thaw(v) for k, v in overrides.items()},
                          f"changes the plant's relative degree from {gamma} to "
                          f"{scn.plant.gamma}", "sweep plants of one relative degree per campaign")
            window = self.options.late_window
            if window is not None and window[1] > scn.t_final * (1 + 1e-12):
                raise bad("late_window", list(window), f"ends after the horizon t_final = "
                          f"{scn.t_final:g} s", "end the window at or before t_final")

    # ------------------------------------------------------------ views
    @property
    def scenario(self) -> dict[str, Any]:
        """The scenario dict (a fresh copy; campaign overrides and box applied)."""
        return json.loads(self.scenario_json)

    @cached_property
    def base_scenario(self) -> Scenario:
        """The scenario before grid overrides."""
        return scenario_from_dict(self.scenario, source=self.source)

    @property
    def box_names(self) -> tuple[str, ...]:
        """Names of the sampled coefficients (may be empty)."""
        box = self.base_scenario.box
        return () if box is None else box.names

    @property
    def grid_keys(self) -> tuple[str, ...]:
        """Dotted keys of the grid."""
        return tuple(k for k, _ in self.grid)

    @property
    def n_grid(self) -> int:
        """Number of grid combinations (1 without a grid)."""
        return math.prod(len(v) for _, v in self.grid)

    @property
    def n_points(self) -> int:
        """Total number of points."""
        return self.n_grid * self.samples

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.n_points // self.chunk_size)

    @property
    def order(self) -> int:
        """Relative degree gamma: how many ``z^(i)``, ``e^(i)`` each point reports."""
        return self.base_scenario.plant.gamma

    @cached_property
    def box_samples(self) -> np.ndarray:
        """The seeded draw, shape (samples, len(box_names)), read-only."""
        box = self.base_scenario.box
        out = np.zeros((self.samples, 0)) if box is None else box.sample(self.samples, self.seed)
        out.setflags(write=False)
        return out

    def grid_point(self, g: int) -> tuple[tuple[str, Any], ...]:
        """The (key, value) pairs of grid combination ``g`` (first key varies slowest).

        Parameters
        ----------
        g : int
            Index of the grid combination, ``0 <= g < n_grid``.
        """
        if not 0 <= g < self.n_grid:
            raise ParameterError(invalid("g", g, f"is outside 0..{self.n_grid - 1}",
                                         "give a grid index of this campaign"))
        values = []
        for _, candidates in reversed(self.grid):
            g, r = divmod(g, len(candidates))
            values.append(candidates[r])
        return tuple(zip(self.grid_keys, reversed(values), strict=True))

    def point(self, index: int) -> Point:
        """Point ``index`` (0 <= index < n_points).

        Parameters
        ----------
        index : int
            Point index, ``0 <= index < n_points``.
        """
        if not (is_integer(index, numpy=True) and 0 <= index < self.n_points):
            raise ParameterError(invalid("index", index, f"is outside 0..{self.n_points - 1}",
                                         "give a point index of this campaign"))
        g, s = divmod(int(index), self.samples)
        row = self.box_samples[s]
        return Point(index=int(index), grid_index=g, grid=self.grid_point(g),
                     box=tuple((n, float(v)) for n, v in zip(self.box_names, row, strict=True)))

    def chunks(self) -> list[Chunk]:
        """All chunks, in order."""
        return [Chunk(c, c * self.chunk_size, min(self.n_points, (c + 1) * self.chunk_size))
                for c in range(self.n_chunks)]

    def chunk_points(self, chunk: Chunk) -> list[Point]:
        """The points of one chunk.

        Parameters
        ----------
        chunk : Chunk
            One chunk of the campaign.
        """
        return [self.point(i) for i in range(chunk.start, chunk.stop)]

    def iter_points(self) -> Iterator[Point]:
        """Every point, in index order."""
        for i in range(self.n_points):
            yield self.point(i)

    # ------------------------------------------------------------ identity
    def to_dict(self) -> dict[str, Any]:
        """Everything that defines the results (JSON-able; name and description excluded)."""
        opts = self.options
        return {
            "samples": self.samples, "seed": self.seed, "chunk_size": self.chunk_size,
            "grid": [[k, _thaw(v)] for k, v in self.grid],
            "box": [[n, list(b)] for n, b in (self.base_scenario.box.intervals.items()
                                              if self.base_scenario.box else [])],
            "late_window": None if opts.late_window is None else list(opts.late_window),
            "save_every": opts.save_every, "keep_trajectories": opts.keep_trajectories,
        }

    @property
    def scenario_hash(self) -> str:
        """SHA-256 of the canonical scenario JSON."""
        return _sha(self.scenario_json)

    @property
    def campaign_hash(self) -> str:
        """SHA-256 of the canonical campaign JSON (:meth:`to_dict`) and the scenario."""
        return _sha(_canonical_json(self.to_dict()) + self.scenario_json)


def _validated(data: Mapping[str, Any], source: str, what: str) -> Scenario:
    try:
        return scenario_from_dict(data, source=f"{source} ({what})")
    except ScenarioError:
        raise
    except ParameterError as exc:  # constructor errors not wrapped by config
        raise ScenarioError(f"{source} ({what}): {exc}") from exc


def _check_grid(grid: Mapping[str, Any], bad: Any) -> tuple[tuple[str, tuple], ...]:
    if not isinstance(grid, Mapping):
        raise bad("grid", grid, "is not a table", 'write [campaign.grid] with "dotted.key" = [...]')
    out = []
    for key, values in flatten(grid).items():
        label = f"grid.{json.dumps(key)}"
        if key.split(".")[0] == "box":
            raise bad(label, values, "sweeps the box, which is sampled, not swept",
                      "give the intervals in [campaign.box]")
        if key == "name":
            raise bad(label, values, "would rename the scenario", "remove it")
        if not isinstance(values, list | tuple) or not values:
            raise bad(label, values, "is not a non-empty array of candidate values",
                      f"write e.g. {json.dumps(key)} = [0.04, 0.05]")
        frozen = tuple(_freeze(v) for v in values)
        if len(set(frozen)) != len(frozen):
            raise bad(label, values, "repeats a value", "give each candidate value once")
        try:
            _canonical_json([_thaw(v) for v in frozen])
        except (TypeError, ValueError) as exc:
            raise bad(label, values, f"is not JSON-able ({exc})", "use numbers, strings, "
                      "booleans, arrays and tables") from exc
        out.append((key, frozen))
    return tuple(out)
