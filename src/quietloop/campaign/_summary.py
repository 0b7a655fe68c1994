"""What a campaign found: fraction unstable, worst points, error distributions, figures."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from types import MappingProxyType
from typing import Any

import numpy as np

from .._scenario import is_number
from ._store import StoreContents, read_store

__all__ = ["QUANTILES", "CampaignSummary"]

#: quantiles reported for every error
QUANTILES = (0.5, 0.9, 0.99, 1.0)
_WORST = 5


def _scalar_column(values: np.ndarray) -> tuple[np.ndarray, int | None] | None:
    """A grid column as floats: numbers as they are; arrays of numbers of one length that
    differ in one position only by that entry (e.g. the swept one of several frequencies).

    Returns ``(values, position)`` (position None for numbers), or None.
    """
    if all(is_number(v) for v in values):
        return np.array(values, dtype=float), None
    if not all(isinstance(v, list) and v and all(is_number(x) for x in v) for v in values):
        return None
    if len({len(v) for v in values}) != 1:
        return None
    arr = np.array(list(values), dtype=float)
    varying = np.flatnonzero(np.ptp(arr, axis=0) > 0) if arr.size else []
    if len(varying) > 1:
        return None
    pos = int(varying[0]) if len(varying) else 0
    return arr[:, pos], pos


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr

    good = np.isfinite(x) & np.isfinite(y)
    if good.sum() < 3 or np.ptp(x[good]) == 0 or np.ptp(y[good]) == 0:
        return float("nan")
    return float(spearmanr(x[good], y[good]).statistic)


def _clean(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


@dataclass(frozen=True)
class CampaignSummary:
    """Summary of the points stored for a campaign.

    Attributes
    ----------
    name : str
    store : str
        Path of the store.
    points : int
        Points of the campaign; ``completed`` of them are stored.
    completed, stable, unstable, invalid : int
        Stored points, and how many were stable, unstable, or had an invalid plant.
    fraction_unstable : float
        ``unstable / (completed - invalid)`` (NaN when nothing was simulated).
    order : int
        Relative degree: errors ``e0 .. e{order-1}``.
    late_window : (float, float) or None
        Window of the sups (None: the last half of each run).
    parameters : tuple of str
        Box coefficients and the grid keys with numeric values (``key[i]`` for
        arrays that differ in entry ``i`` only).
    influence : mapping of str to float
        Spearman correlation of each parameter with the margin (``-growth_rate``).
    worst_growth : tuple of dict
        Up to 5 points with the largest growth rate (the unstable ones first).
    worst_error : tuple of dict
        Up to 5 stable points with the largest ``sup_e{order-1}``.
    quantiles : mapping of str to mapping of str to float
        ``{"sup_e3": {"q0.5": ..., "q0.9": ..., "q0.99": ..., "max": ...}, ...}``
        over the stable points, for every ``sup_z<i>``, ``sup_e<i>``, ``sup_u``.
    columns : mapping of str to ndarray
        Every stored column (read-only), for further analysis and the figures.
    parameter_values : mapping of str to ndarray
        The values of each of :attr:`parameters`, one per stored point.
    """

    name: str
    store: str
    points: int
    completed: int
    stable: int
    unstable: int
    invalid: int
    fraction_unstable: float
    order: int
    late_window: tuple[float, float] | None
    parameters: tuple[str, ...]
    influence: Mapping[str, float]
    worst_growth: tuple[dict[str, Any], ...]
    worst_error: tuple[dict[str, Any], ...]
    quantiles: Mapping[str, Mapping[str, float]]
    columns: Mapping[str, np.ndarray] = field(repr=False)
    parameter_values: Mapping[str, np.ndarray] = field(repr=False, default_factory=dict)

    # ------------------------------------------------------------ building
    @classmethod
    def from_store(cls, store: str | PathLike | StoreContents) -> CampaignSummary:
        """Summarise a store (complete or not).

        Parameters
        ----------
        store : path or StoreContents
            A store file, or its contents as read by :func:`read_store`.
        """
        contents = store if isinstance(store, StoreContents) else read_store(store)
        meta, cols = contents.meta, contents.columns
        order = int(meta["order"])
        campaign = json.loads(meta["campaign_json"])
        box_names = json.loads(meta["box_names"])
        status = cols["status"]
        stable_mask = cols["stable"]
        invalid_mask = status == "invalid"
        n = contents.n_rows
        n_invalid = int(invalid_mask.sum())
        n_stable = int(stable_mask.sum())
        n_unstable = n - n_stable - n_invalid
        simulated = n - n_invalid
        margin = -cols["growth_rate"]
        params: dict[str, np.ndarray] = {b: cols[b] for b in box_names}
        grid_keys = json.loads(meta["grid_keys"])
        for key in grid_keys:
            found = _scalar_column(cols[key])
            if found is not None and found[0].size and np.ptp(found[0]) > 0:
                params[key if found[1] is None else f"{key}[{found[1]}]"] = found[0]
        influence = {p: _spearman(v, margin) for p, v in params.items()}
        names = box_names + grid_keys

        def describe(i: int) -> dict[str, Any]:
            out = {"index": int(cols["idx"][i]), "status": status[i],
                   "stable": bool(stable_mask[i])}
            out.update({k: _clean(cols[k][i]) for k in names})
            out.update({k: _clean(cols[k][i]) for k in ("growth_rate", f"sup_e{order - 1}")})
            return out

        growth = np.where(invalid_mask, -np.inf, np.nan_to_num(cols["growth_rate"], nan=-np.inf))
        by_growth = [i for i in np.argsort(-growth, kind="stable") if not invalid_mask[i]]
        worst_growth = tuple(describe(i) for i in by_growth[:_WORST])
        err = np.where(stable_mask, np.nan_to_num(cols[f"sup_e{order - 1}"], nan=-np.inf), -np.inf)
        by_err = [i for i in np.argsort(-err, kind="stable") if stable_mask[i]]
        worst_error = tuple(describe(i) for i in by_err[:_WORST])
        quantiles: dict[str, Mapping[str, float]] = {}
        for key in [f"sup_z{i}" for i in range(order)] + [f"sup_e{i}" for i in range(order)] + [
                "sup_u"]:
            vals = cols[key][stable_mask]
            vals = vals[np.isfinite(vals)]
            quantiles[key] = MappingProxyType({
                ("max" if q == 1.0 else f"q{q:g}"): (float(np.quantile(vals, q)) if vals.size
                                                     else float("nan")) for q in QUANTILES})
        window = campaign.get("late_window")
        return cls(
            name=meta["name"], store=str(contents.path), points=int(meta["n_points"]),
            completed=n, stable=n_stable, unstable=n_unstable, invalid=n_invalid,
            fraction_unstable=n_unstable / simulated if simulated else float("nan"),
            order=order, late_window=None if window is None else (window[0], window[1]),
            parameters=tuple(params), influence=MappingProxyType(influence),
            worst_growth=worst_growth, worst_error=worst_error,
            quantiles=MappingProxyType(quantiles), columns=cols,
            parameter_values=MappingProxyType(params))

    # ------------------------------------------------------------ reports
    @property
    def most_influential(self) -> tuple[str, ...]:
        """Parameters by decreasing ``|Spearman rho|`` with the margin (NaN last)."""
        return tuple(sorted(self.parameters, key=lambda p: -abs(np.nan_to_num(
            self.influence[p], nan=-1.0))))

    def to_dict(self) -> dict[str, Any]:
        """Everything but the columns, JSON-able (NaN as null, infinities as strings)."""
        return {
            "name": self.name, "store": self.store, "points": self.points,
            "completed": self.completed, "stable": self.stable, "unstable": self.unstable,
            "invalid": self.invalid, "fraction_unstable": _clean(self.fraction_unstable),
            "order": self.order,
            "late_window": None if self.late_window is None else list(self.late_window),
            "influence": {k: _clean(v) for k, v in self.influence.items()},
            "worst_growth": list(self.worst_growth), "worst_error": list(self.worst_error),
            "quantiles": {k: {q: _clean(v) for q, v in d.items()}
                          for k, d in self.quantiles.items()},
        }

    def format(self) -> str:
        """A text report."""
        window = ("the last half of each run" if self.late_window is None
                  else f"[{self.late_window[0]:g}, {self.late_window[1]:g}] s")
        lines = [f"campaign {self.name!r}: {self.completed} of {self.points} points stored "
                 f"in {self.store}"]
        frac = ("-" if math.isnan(self.fraction_unstable)
                else f"{100 * self.fraction_unstable:.2f} %")
        lines.append(f"  stable {self.stable}, unstable {self.unstable} ({frac}), invalid plant "
                     f"{self.invalid}")
        if self.parameters:
            lines.append("  Spearman rho of the margin (-growth rate) with: " + ", ".join(
                f"{p} {self.influence[p]:+.3f}" for p in self.most_influential))
        lines.append(f"  sup over {window}, stable points:")
        lines.append("    " + " " * 10 + "".join(f"{q:>12}" for q in
                                                 next(iter(self.quantiles.values()))))
        for key, qs in self.quantiles.items():
            lines.append(f"    {key:<10}" + "".join(f"{v:12.4g}" for v in qs.values()))

        def point(d: Mapping[str, Any]) -> str:
            skip = {"index", "status", "stable"}
            vals = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                             for k, v in d.items() if k not in skip)
            return f"    #{d['index']} [{d['status']}{'' if d['stable'] else ', unstable'}] {vals}"

        if self.worst_growth:
            lines.append("  largest growth rates:")
            lines += [point(d) for d in self.worst_growth]
        if self.worst_error:
            lines.append(f"  largest sup |e{self.order - 1}| among stable points:")
            lines += [point(d) for d in self.worst_error]
        return "\n".join(lines)

    # ------------------------------------------------------------ figures
    def figures(self) -> dict[str, Any]:
        """The two figures of a campaign, as matplotlib Figures (not registered with pyplot).

        ``errors_hist`` shows ``log10 sup |z^(i)|`` and ``log10 sup |e^(i)|`` over
        the late window of the stable points; ``margin_scatter`` shows the margin
        ``-growth_rate`` of every simulated point over the two parameters with
        the largest ``|Spearman rho|`` (unstable points as crosses).  The command
        line saves them as ``errors_hist.png`` and ``margin_scatter.png``.

        Returns
        -------
        dict
            ``{"errors_hist": Figure, "margin_scatter": Figure}``.
        """
        return {"errors_hist": self._hist(), "margin_scatter": self._scatter().figure}

    def plot(self, ax: Any = None) -> Any:
        """The margin scatter of :meth:`figures` on ``ax``; returns the axes.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure, not registered with pyplot).

        Returns
        -------
        matplotlib Axes
        """
        return self._scatter(ax)

    def _hist(self) -> Any:
        from matplotlib.figure import Figure

        g = self.order
        fig = Figure(figsize=(3.2 * g, 5.6), layout="constrained")
        axes = fig.subplots(2, g, squeeze=False)
        stable = self.columns["stable"]
        for row, sym in enumerate(("z", "e")):
            for i in range(g):
                ax = axes[row, i]
                vals = self.columns[f"sup_{sym}{i}"][stable]
                vals = vals[np.isfinite(vals) & (vals > 0)]
                if vals.size:
                    ax.hist(np.log10(vals), bins=min(40, max(5, int(np.sqrt(vals.size)) + 1)),
                            color="C0" if sym == "z" else "C1", edgecolor="white", lw=0.4)
                    ax.axvline(np.log10(np.quantile(vals, 0.99)), color="k", lw=0.8, ls="--",
                               label="99 %")
                    ax.legend(fontsize="x-small")
                else:
                    ax.text(0.5, 0.5, "no stable point", ha="center", transform=ax.transAxes)
                tick = "'" * i if i <= 3 else f"^({i})"
                ax.set_xlabel(f"log10 sup |{sym}{tick}|")
                ax.grid(True, alpha=0.3)
            axes[row, 0].set_ylabel("points")
        window = ("last half" if self.late_window is None
                  else f"[{self.late_window[0]:g}, {self.late_window[1]:g}] s")
        fig.suptitle(f"{self.name}: sup over {window} of the {self.stable} stable points "
                     f"({self.unstable} unstable left out)", fontsize="medium")
        return fig

    def _scatter(self, ax: Any = None) -> Any:
        from matplotlib.colors import TwoSlopeNorm
        from matplotlib.figure import Figure

        cols = self.columns
        valid = cols["status"] != "invalid"
        margin = -cols["growth_rate"]
        finite = valid & np.isfinite(margin)
        unstable = valid & ~cols["stable"]
        if ax is None:
            ax = Figure(figsize=(7, 5.4), layout="constrained").subplots()
        fig = ax.figure
        top = self.most_influential[:2]

        def values(p: str) -> np.ndarray:
            return self.parameter_values[p]

        if not finite.any():
            ax.text(0.5, 0.5, "no simulated point with a finite growth rate", ha="center",
                    transform=ax.transAxes)
        elif len(top) >= 2:
            x, y = values(top[0]), values(top[1])
            m = margin[finite]
            lo, hi = float(np.min(m)), float(np.max(m))
            norm = TwoSlopeNorm(vcenter=0.0, vmin=min(lo, -1e-9), vmax=max(hi, 1e-9))
            sc = ax.scatter(x[finite & ~unstable], y[finite & ~unstable],
                            c=margin[finite & ~unstable], cmap="RdYlGn", norm=norm, s=14,
                            edgecolors="none")
            ax.scatter(x[finite & unstable], y[finite & unstable], c=margin[finite & unstable],
                       cmap="RdYlGn", norm=norm, marker="x", s=24, lw=1.1)
            fig.colorbar(sc, ax=ax, label="margin = -growth rate of the late envelope (1/s)")
            ax.set_xlabel(f"{top[0]} (Spearman rho {self.influence[top[0]]:+.2f})")
            ax.set_ylabel(f"{top[1]} (Spearman rho {self.influence[top[1]]:+.2f})")
            from matplotlib.lines import Line2D

            ax.legend(handles=[
                Line2D([], [], ls="none", marker="o", color="0.4", ms=4, label="stable"),
                Line2D([], [], ls="none", marker="x", color="0.4", ms=5,
                       label=f"unstable ({int(unstable.sum())})")], fontsize="small", loc="best")
        elif len(top) == 1:
            x = values(top[0])
            ax.scatter(x[finite & ~unstable], margin[finite & ~unstable], s=14, label="stable")
            ax.scatter(x[finite & unstable], margin[finite & unstable], marker="x", color="C3",
                       s=22, label="unstable")
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xlabel(top[0])
            ax.set_ylabel("margin = -growth rate (1/s)")
            ax.legend(fontsize="small")
        else:
            ax.hist(margin[finite], bins=30)
            ax.set_xlabel("margin = -growth rate (1/s)")
            ax.set_ylabel("points")
        ax.grid(True, alpha=0.3)
        frac = ("-" if math.isnan(self.fraction_unstable)
                else f"{100 * self.fraction_unstable:.1f} %")
        ax.set_title(f"{self.name}: stability margin, {self.completed} points, {frac} unstable",
                     fontsize="medium")
        return ax
