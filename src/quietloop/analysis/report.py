"""``quietloop analyze``: every stability and noise verdict for a set of designs.

For each design (by default the paper's: the proposed loop with r = 2 and
r = 5, observer (43), (44) as printed and with input injection):

* the exact verdict for the ideal loop F = Q + alpha k R D over the box
  (Kharitonov / zero exclusion),
* the real loop's verdict over the box (vertices + samples + local search),
  with the witness when unstable,
* the margins in h and mu (largest values keeping the worst case stable),
* the rightmost characteristic roots at the nominal plant,
* the worst case of |w -> e^(i)| over a noise band, and a figure of
  |w -> e^(i)(j omega)| for all designs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..scenario import Scenario
from .frequency import check_band, frequency_response, worst_case_band
from .margins import Margin, abscissa_curve, design_margin, has_parameter
from .polynomial import PolynomialVerdict, ideal_loop_robustness
from .robust import RobustnessReport, loop_abscissa, robust_stability
from .roots import rightmost_roots

__all__ = ["AnalysisReport", "DesignAnalysis", "analyze", "paper_designs", "plot_margins"]

PLOT_BAND = (1e2, 2e4)
PAPER_NOISE = (500.0, 1000.0, 1e4)


@dataclass(frozen=True)
class DesignAnalysis:
    """Everything :func:`analyze` finds about one design."""

    id: str
    label: str
    nominal_rightmost: list[list[float]]
    nominal_abscissa: float
    robust: RobustnessReport
    kharitonov: PolynomialVerdict
    h_margin: Margin | None
    mu_margin: Margin | None
    band: tuple[float, float]
    band_worst: list[float]
    band_worst_omega: list[float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the schema of ``quietloop analyze --json``)."""
        return {
            "label": self.label,
            "nominal_rightmost": self.nominal_rightmost,
            "nominal_abscissa": self.nominal_abscissa,
            "robust": self.robust.to_dict(),
            "kharitonov_hurwitz": self.kharitonov.hurwitz if self.kharitonov else None,
            "ideal_loop": self.kharitonov.to_dict() if self.kharitonov else None,
            "h_margin": self.h_margin.value if self.h_margin else None,
            "mu_margin": self.mu_margin.value if self.mu_margin else None,
            "h_margin_detail": self.h_margin.to_dict() if self.h_margin else None,
            "mu_margin_detail": self.mu_margin.to_dict() if self.mu_margin else None,
            "band": list(self.band),
            "band_worst": self.band_worst,
            "band_worst_omega": self.band_worst_omega,
        }


@dataclass(frozen=True)
class AnalysisReport:
    """Analyses of several designs, with their frequency responses for the figure."""

    designs: dict[str, DesignAnalysis]
    responses: dict[str, tuple[np.ndarray, np.ndarray]]  # id -> (omega, |w -> e_i|, (N, g))

    def to_dict(self) -> dict[str, Any]:
        """``{"designs": {id: {...}}}``."""
        return {"designs": {k: d.to_dict() for k, d in self.designs.items()}}

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON."""
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2))
        return path

    def format(self) -> str:
        """Text report."""
        lines = []
        for d in self.designs.values():
            lines.append(f"[{d.id}] {d.label}")
            kh = d.kharitonov
            lines.append(f"  ideal loop F = Q + alpha k R D over the box ({kh.method}): "
                         + ("robustly Hurwitz" if kh.hurwitz else
                            f"NOT robustly Hurwitz, witness {kh.witness}"))
            lines.append(f"  real loop over the box: {d.robust.message}")
            roots = ", ".join(f"{r[0]:.4g}{r[1]:+.4g}j" for r in d.nominal_rightmost[:4])
            lines.append(f"  nominal rightmost roots: {roots}  (abscissa {d.nominal_abscissa:.4g})")
            for m in (d.h_margin, d.mu_margin):
                if m is None:
                    continue
                val = "none found" if m.value is None else f"{m.value:.4g} s"
                lines.append(f"  {m.parameter} margin: {val} (design {m.design_value:g}, bracket "
                             f"[{m.bracket[0]:.4g}, {m.bracket[1]:.4g}]; check: {m.confirmed})")
            lines.append(f"  worst |w -> e^(i)| over {d.band[0]:g}-{d.band[1]:g} rad/s: " + "  ".join(
                f"{g:.4g} @ {w:.1f}" for g, w in zip(d.band_worst, d.band_worst_omega, strict=True)))
            lines.append("")
        return "\n".join(lines)

    def plot_frequency(self, path: str | Path) -> Path:
        """|w -> e^(i)(j omega)|, one panel per i, all designs, paper noise frequencies marked."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        g = next(iter(self.responses.values()))[1].shape[1]
        fig, axes = plt.subplots(2, (g + 1) // 2, figsize=(13, 8), constrained_layout=True,
                                 squeeze=False)
        for i, ax in enumerate(axes.flat[:g]):
            for k, (w, mag) in self.responses.items():
                d = self.designs[k]
                style = "-" if not d.robust.unstable or d.nominal_abscissa < 0 else "--"
                unstable_note = " (unstable at nominal)" if d.nominal_abscissa >= 0 else ""
                ax.loglog(w, mag[:, i], style, lw=0.9, label=f"{k}{unstable_note}")
            for wn in PAPER_NOISE:
                ax.axvline(wn, color="0.4", ls=":", lw=1)
            band = next(iter(self.designs.values())).band
            ax.axvspan(*band, color="C8", alpha=0.12, lw=0)
            ax.set_title(f"|w -> e{i}(j omega)|  (dotted: the paper's noise 500, 1000, 10^4 rad/s; "
                         f"shaded: band {band[0]:g}-{band[1]:g})", fontsize="small")
            ax.set_xlabel("omega [rad/s]")
            ax.set_ylabel(f"|e{i}| per unit noise")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize="x-small", loc="lower left")
        for ax in axes.flat[g:]:
            ax.set_visible(False)
        fig.suptitle("Noise to estimation error, exact delays, nominal plant of Table 1")
        path = Path(path)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path


def plot_margins(report: AnalysisReport, path: str | Path) -> Path | None:
    """Worst spectral abscissa against h and against mu for each design that has them.

    Returns None when no design had margins computed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    margins = [(d.id, m) for d in report.designs.values() for m in (d.h_margin, d.mu_margin) if m]
    if not margins:
        return None
    fig, axes = plt.subplots(1, len(margins), figsize=(4.5 * len(margins), 3.8),
                             constrained_layout=True, squeeze=False)
    for ax, (key, m) in zip(axes[0], margins, strict=True):
        m.plot(ax)
        ax.set_title(f"{key}: worst case over the points followed", fontsize="small")
    fig.suptitle("How small is small? Worst abscissa over the box against h and mu")
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def paper_designs() -> dict[str, Scenario]:
    """The paper's designs (Table 1 rows) with the box Xi, keyed by the reproduce row ids."""
    from .. import paper

    return {row: paper.table1_scenario(row) for row in
            ("proposed_r2", "proposed_r5", "hgo", "lphgo", "lphgo_injected")}


def analyze(
    designs: dict[str, Scenario] | None = None,
    *,
    band: tuple[float, float] = (400.0, 600.0),
    samples: int = 32,
    seed: int = 0,
    search_starts: int = 2,
    search_budget: int = 24,
    margins: bool = True,
    margin_points: int = 4,
    plot_points: int = 6000,
    progress: bool = False,
) -> AnalysisReport:
    """Analyse designs (default: the paper's five).

    Parameters
    ----------
    designs : dict of str to Scenario, optional
        Each scenario's ``box`` is the uncertainty set; its plant the nominal point.
    band : (float, float)
        Noise band in rad/s for the worst-case |w -> e^(i)|.
    samples, seed, search_starts, search_budget : int
        Budget of the robust search (see :func:`robust_stability`).
    margins : bool
        Compute the h and mu margins (the costly part).
    margin_points : int
        Box points followed by the margins: the worst ones of the robust search.
    plot_points : int
        Frequencies of the figure (log-spaced over 1e2..2e4 rad/s).
    progress : bool
        Progress bars on stderr.

    Returns
    -------
    AnalysisReport
    """
    band = check_band(band)  # before any costly step
    designs = designs or paper_designs()
    out, responses = {}, {}
    omega = np.geomspace(*PLOT_BAND, plot_points)
    for key, scn in designs.items():
        if scn.box is None:
            from ..errors import ParameterError, invalid

            raise ParameterError(invalid(f"designs[{key!r}].box", None, "is missing",
                                         "give the scenario a box (the uncertainty set)"))
        loop = scn.loop()
        g = scn.plant.gamma
        errs = [f"e{i}" for i in range(g)]
        spec = rightmost_roots(loop, k=6, strict=False)
        robust = robust_stability(scn.box, scn.law, samples=samples, seed=seed,
                                  search_starts=search_starts, search_budget=search_budget,
                                  progress=progress)
        kh = ideal_loop_robustness(scn.box, scn.law)
        h_m = mu_m = None
        if margins:
            order = np.argsort(-robust.abscissae)[:margin_points]
            pts = robust.points[order]
            if has_parameter(scn.law, "h"):
                h_m = _with_sweep(design_margin(scn.box, scn.law, "h", points=pts), scn, pts)
            if has_parameter(scn.law, "mu"):
                mu_m = _with_sweep(design_margin(scn.box, scn.law, "mu", points=pts), scn, pts)
        bw = worst_case_band(loop, band, "w", errs)
        fr = frequency_response(loop, omega, "w", errs)
        responses[key] = (omega, np.abs(fr.response[:, :, 0]))
        out[key] = DesignAnalysis(
            id=key, label=scn.description, nominal_rightmost=spec.to_list(),
            nominal_abscissa=float(spec.abscissa) if len(spec) else float(
                loop_abscissa(scn.box, scn.law, _nominal_point(scn))),
            robust=robust, kharitonov=kh, h_margin=h_m, mu_margin=mu_m, band=tuple(band),
            band_worst=[float(bw.gain_worst[e]) for e in errs],
            band_worst_omega=[float(bw.omega_worst[e]) for e in errs],
        )
    return AnalysisReport(out, responses)


def _with_sweep(m: Margin, scn: Scenario, pts: np.ndarray) -> Margin:
    """Add a sweep from a quarter to twice the design value to the margin's curve."""
    values = np.geomspace(m.design_value / 4, 2 * m.design_value, 7)
    extra = abscissa_curve(scn.box, scn.law, m.parameter, values, pts)
    return replace(m, curve=sorted(m.curve + extra))


def _nominal_point(scn: Scenario) -> np.ndarray:
    coeffs = scn.plant.coefficients
    return np.array([coeffs[n] for n in scn.box.names])
