"""``quietloop analyze`` and ``quietloop certify``: verdicts for a set of designs.

For each design (by default the paper's Table 1 rows: the proposed loop with
r = 2 and r = 5, observer (43), (44) as printed and with input injection):

* **the certificate** over the box
  (:func:`~quietloop.analysis._certificate._certificate.robust_stability_margin`):
  certified bounds on the stability margin m* and the robust decay rate beta*,
  a witness when unstable; a proof or a witness, never a sampled guess;
* the exact verdict for the ideal loop F = Q + alpha k R D (Kharitonov);
* certified margins in h and mu (largest values with a proof of m* > 1);
* the rightmost characteristic roots at the nominal plant;
* the worst ``|w -> e^(i)|`` over a noise band at the nominal plant and over the
  whole box (exact), and the figures.

Only where the certificate cannot be formed (a controller outside its
conditions) or stays inconclusive does ``analyze`` fall back to the sampled
search of :func:`~quietloop.analysis._certificate._robust.robust_stability`, and it says so.
Figures are returned as matplotlib Figures; the CLI saves them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._errors import DelayStructureError, ParameterError
from .._scenario import Scenario
from ..analysis import (
    M_SLACK,
    MAX_BOXES,
    TIME_LIMIT,
    CertificateResult,
    CertifyReport,
    IdealLoopResult,
    JsonReport,
    MarginResult,
    RobustSearchResult,
    certified_margin,
    certify_designs,
    check_band,
    frequency_response,
    ideal_loop_robustness,
    margin_sweep,
    require_box,
    rightmost_roots,
    robust_stability,
    robust_stability_margin,
    tunable_parameters,
    worst_case_band,
    worst_case_gain,
)

__all__ = ["AnalysisReport", "CertifyReport", "DesignAnalysis", "analyze", "certify",
           "paper_designs"]

PLOT_BAND = (1e2, 2e4)
PAPER_NOISE = (500.0, 1000.0, 1e4)


def paper_designs() -> dict[str, Scenario]:
    """The paper's designs (Table 1 rows) with the box Xi, keyed by the reproduce row ids."""
    from . import _paper as paper

    return {row: paper.table1_scenario(row) for row in
            ("proposed_r2", "proposed_r5", "hgo", "lphgo", "lphgo_injected")}


def _certificate(scn: Scenario) -> tuple[CertificateResult | None, str]:
    try:
        # the report shows the witness's rightmost roots too (an independent check of its
        # proved zero, ~0.1 s a witness)
        return robust_stability_margin(scn.box, scn.law, witness_roots=True), ""
    except DelayStructureError as exc:
        return None, str(exc)


# ------------------------------------------------------------------- certify
def certify(designs: dict[str, Scenario] | None = None, *, beta: float = 0.0,
            scaling: str = "nominal", slack: float = M_SLACK,
            band: tuple[float, float] | None = None, max_boxes: int = MAX_BOXES,
            time_limit: float = TIME_LIMIT, progress: bool = False) -> CertifyReport:
    """Certificates of designs (default: the paper's five).

    The certificates are :func:`~quietloop.analysis._certificate._certify_report.certify_designs`'s, the
    result the design page reads too.

    Parameters
    ----------
    designs : dict of str to Scenario, optional
        Each needs a box.
    beta : float, optional
        Certify ``Re lambda < -beta`` (1/s) instead of plain stability, as in
        :func:`~quietloop.analysis._certificate._certificate.robust_stability_margin`.
    scaling : {"nominal", "center"}, optional
        Scale each box about its nominal point or about its centre.
    slack : float, optional
        Relative gap between the certified lower bound and the float estimate of m*.
    band : (float, float), optional
        A noise band (rad/s): each design also gets, per output ``z_i``, ``e_i``, ``u``, the
        worst ``|w -> output|`` over the box and the band with a proved upper bound
        (:func:`~quietloop.analysis._gains._worst_gain.worst_case_gain` with ``rigorous=True``).
    max_boxes, time_limit : int, float, optional
        The subdivision's budget for a family whose parameters enter nonlinearly (pieces,
        seconds), as in :func:`~quietloop.analysis._certificate._certificate.robust_stability_margin`.
    progress : bool, optional
        A progress bar of the subdivision on stderr.

    Returns
    -------
    CertifyReport

    Raises
    ------
    ParameterError
        For a design without a box, or a bad ``beta``, ``scaling`` or ``slack``.
    DelayStructureError
        For a controller outside the certificate's conditions.
    """
    return certify_designs(designs or paper_designs(), beta=beta, scaling=scaling, slack=slack,
                           band=band, max_boxes=max_boxes, time_limit=time_limit,
                           progress=progress)


# ------------------------------------------------------------------- analyze
@dataclass(frozen=True)
class DesignAnalysis:
    """Everything :func:`analyze` finds about one design."""

    id: str
    label: str
    nominal_rightmost: list[list[float]]
    nominal_abscissa: float
    certificate: CertificateResult | None
    search: RobustSearchResult | None
    kharitonov: IdealLoopResult
    h_margin: MarginResult | None
    mu_margin: MarginResult | None
    band: tuple[float, float]
    band_worst: list[float]
    band_worst_omega: list[float]
    band_worst_box: list[float] | None
    note: str = ""

    @property
    def verdict(self) -> str:
        """The certificate's verdict, or the search's (labelled as such)."""
        if self.certificate is not None and self.certificate.verdict != "inconclusive":
            return self.certificate.verdict
        if self.search is not None:
            return f"{self.search.verdict} (search, not a proof)"
        return "inconclusive"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the schema of ``quietloop analyze --json``)."""
        return {
            "label": self.label,
            "verdict": self.verdict,
            "certificate": self.certificate.to_dict() if self.certificate else None,
            "search": self.search.to_dict() if self.search else None,
            "nominal_rightmost": self.nominal_rightmost,
            "nominal_abscissa": self.nominal_abscissa,
            "kharitonov_hurwitz": self.kharitonov.hurwitz,
            "ideal_loop": self.kharitonov.to_dict(),
            "h_margin": self.h_margin.lower if self.h_margin else None,
            "mu_margin": self.mu_margin.lower if self.mu_margin else None,
            "h_margin_detail": self.h_margin.to_dict() if self.h_margin else None,
            "mu_margin_detail": self.mu_margin.to_dict() if self.mu_margin else None,
            "band": list(self.band),
            "band_worst": self.band_worst,
            "band_worst_omega": self.band_worst_omega,
            "band_worst_box": self.band_worst_box,
            "note": self.note,
        }


@dataclass(frozen=True)
class AnalysisReport(JsonReport):
    """Analyses of several designs, with their frequency responses for the figure."""

    designs: dict[str, DesignAnalysis]
    responses: dict[str, tuple[np.ndarray, np.ndarray]]  # id -> (omega, |w -> e_i|, (N, g))
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """``{"designs": {id: {...}}}``."""
        return {"designs": {k: d.to_dict() for k, d in self.designs.items()},
                "seconds": self.seconds}

    def format(self) -> str:
        """Text report."""
        lines = []
        for d in self.designs.values():
            lines.append(f"[{d.id}] {d.label}")
            kh = d.kharitonov
            lines.append(f"  ideal loop F = Q + alpha k R D over the box ({kh.method}): "
                         + ("robustly Hurwitz" if kh.hurwitz else
                            f"NOT robustly Hurwitz, witness {kh.witness}"))
            if d.certificate is not None:
                lines.append(f"  real loop over the box, certificate: {d.certificate.message}")
            if d.search is not None:
                lines.append(f"  real loop over the box, search (not a proof): {d.search.message}")
            if d.note:
                lines.append(f"  note: {d.note}")
            roots = ", ".join(f"{r[0]:.4g}{r[1]:+.4g}j" for r in d.nominal_rightmost[:4])
            lines.append(f"  nominal rightmost roots: {roots}  (abscissa {d.nominal_abscissa:.4g})")
            for m in (d.h_margin, d.mu_margin):
                if m is None:
                    continue
                if m.lower is None:
                    val = "none certified"
                elif m.interval_text:
                    val = m.interval_text
                else:
                    val = (f"proved at {m.parameter} = {m.lower:.4g} (m* > 1 there; the values "
                           "between it and the design are not covered by that proof)")
                lines.append(f"  largest {m.parameter}: {val}; {m.upper_text} "
                             f"(design {m.design_value:g})")
            lines.append(f"  worst |w -> e^(i)| over {d.band[0]:g}-{d.band[1]:g} rad/s, nominal: "
                         + "  ".join(f"{g:.4g} @ {w:.1f}" for g, w in
                                     zip(d.band_worst, d.band_worst_omega, strict=True)))
            if d.band_worst_box is not None:
                lines.append("  ... and over the whole box (a search, not a bound): "
                             + "  ".join(f"{g:.4g}" for g in d.band_worst_box))
            lines.append("")
        return "\n".join(lines)

    def frequency_figure(self) -> Any:
        """``|w -> e^(i)(j omega)|``, one panel per i, all designs, paper noise frequencies marked."""
        import matplotlib.figure

        g = next(iter(self.responses.values()))[1].shape[1]
        fig = matplotlib.figure.Figure(figsize=(13, 8), constrained_layout=True)
        axes = fig.subplots(2, (g + 1) // 2, squeeze=False)
        for i, ax in enumerate(axes.flat[:g]):
            for k, (w, mag) in self.responses.items():
                d = self.designs[k]
                style = "--" if d.nominal_abscissa >= 0 else "-"
                note = " (unstable at nominal)" if d.nominal_abscissa >= 0 else ""
                ax.loglog(w, mag[:, i], style, lw=0.9, label=f"{k}{note}")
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
        return fig

    def margins_figure(self) -> Any | None:
        """m* against h and against mu for each design that has them (None if none)."""
        import matplotlib.figure

        margins = [(d.id, m) for d in self.designs.values() for m in (d.h_margin, d.mu_margin)
                   if m]
        if not margins:
            return None
        fig = matplotlib.figure.Figure(figsize=(4.5 * len(margins), 3.8),
                                       constrained_layout=True)
        axes = fig.subplots(1, len(margins), squeeze=False)
        for ax, (key, m) in zip(axes[0], margins, strict=True):
            m.plot(ax)
            ax.set_title(f"{key}: margin over the box against {m.parameter}", fontsize="small")
        fig.suptitle("How small is small? Certified stability margin m* against h and mu")
        return fig


def _with_sweep(m: MarginResult, scn: Scenario, progress: bool) -> MarginResult:
    """Add m* and beta* from a quarter to twice the design value (for the figure)."""
    values = np.geomspace(m.design_value / 4, 2 * m.design_value, 7)
    return replace(m, sweep=margin_sweep(scn.box, scn.law, m.parameter, values,
                                         progress=progress))


def _nominal_abscissa(spec: Any, loop: Any) -> float:
    if len(spec):
        return float(spec.abscissa)
    return float(np.max(np.linalg.eigvals(loop.A).real)) if loop.n_states else -np.inf


def analyze(
    designs: dict[str, Scenario] | None = None,
    *,
    band: tuple[float, float] = (400.0, 600.0),
    margins: bool = True,
    samples: int = 32,
    seed: int = 0,
    plot_points: int = 6000,
    progress: bool = False,
) -> AnalysisReport:
    """Analyse designs (default: the paper's five).

    Parameters
    ----------
    designs : dict of str to Scenario, optional
        Each scenario's ``box`` is the uncertainty set; its plant the nominal point.
    band : (float, float)
        Noise band in rad/s for the worst case ``|w -> e^(i)|``.
    margins : bool
        Compute the certified h and mu margins.
    samples, seed : int
        Budget of the fallback search, used only where the certificate cannot decide.
    plot_points : int
        Frequencies of the figure (log-spaced over 1e2..2e4 rad/s).
    progress : bool
        Progress lines on stderr.

    Returns
    -------
    AnalysisReport
    """
    import sys

    start = time.perf_counter()
    band = check_band(band)  # before any costly step
    designs = designs or paper_designs()
    out, responses = {}, {}
    omega = np.geomspace(*PLOT_BAND, plot_points)
    for key, scn in designs.items():
        require_box(key, scn)
        if progress:
            print(f"... analysing {key}", file=sys.stderr, flush=True)
        loop = scn.loop()
        g = scn.plant.gamma
        errs = [f"e{i}" for i in range(g)]
        spec = rightmost_roots(loop, k=6, strict=False)
        cert, why = _certificate(scn)
        search = None
        note = ""
        if cert is None or cert.verdict == "inconclusive":
            note = why or f"certificate inconclusive ({cert.reason}); search added"
            search = robust_stability(scn.box, scn.law, samples=samples, seed=seed,
                                      progress=progress)
        kh = ideal_loop_robustness(scn.box, scn.law)
        h_m = mu_m = None
        if margins and cert is not None:
            names = tunable_parameters(scn.law)
            if "h" in names:
                h_m = _with_sweep(certified_margin(scn.box, scn.law, "h"), scn, progress)
            if "mu" in names:
                mu_m = _with_sweep(certified_margin(scn.box, scn.law, "mu"), scn, progress)
        bw = worst_case_band(loop, band, "w", errs)
        box_worst = None  # a gain over the box means something only if every member is stable
        if cert is not None and cert.robust:
            try:
                box_worst = [float(worst_case_gain(scn.box, scn.law, e, "w", band).gain)
                             for e in errs]
            except ParameterError:  # the box enters H non-affinely: no exact worst case
                box_worst = None
        fr = frequency_response(loop, omega, "w", errs)
        responses[key] = (omega, np.abs(fr.response[:, :, 0]))
        out[key] = DesignAnalysis(
            id=key, label=scn.description, nominal_rightmost=spec.to_list(),
            nominal_abscissa=_nominal_abscissa(spec, loop), certificate=cert, search=search,
            kharitonov=kh, h_margin=h_m, mu_margin=mu_m, band=tuple(band),
            band_worst=[float(bw.gain_worst[e]) for e in errs],
            band_worst_omega=[float(bw.omega_worst[e]) for e in errs],
            band_worst_box=box_worst, note=note,
        )
    return AnalysisReport(out, responses, time.perf_counter() - start)
