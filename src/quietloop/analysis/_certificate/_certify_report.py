"""The certificates of a set of designs: what ``quietloop certify`` proves, writes and prints.

:func:`certify_designs` proves or refutes the robust stability of each design over its box
(:func:`~quietloop.analysis._certificate._certificate.robust_stability_margin`) and, with a noise band,
bounds the worst ``|w -> output|`` of each output over the box and the band
(:func:`~quietloop.analysis._gains._worst_gain.worst_case_gain` with ``rigorous=True``).  Its result,
:class:`CertifyReport`, is structured data: the :class:`~quietloop.analysis.CertificateResult`
of each design, the proved gains, the verdict of the whole set and the JSON of ``certify
--json``; its text (:meth:`CertifyReport.design_lines`, :func:`witness_text`) and its figure
are made from those fields.

It sits in the analysis layer so that everything above reads the same result: the application
layer's :func:`quietloop.app.certify` (the paper's designs by default), the command line that
prints it, and the design page, which shows its verdict, witness and lines.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._lib import dumps as strict_dumps
from ..._model import summary_outputs
from ..._scenario import Scenario
from .._characteristic._exclusion import M_SLACK
from .._frequency._band import check_band
from .._gains._worst_gain import worst_case_gain
from ._certificate import CertificateResult, robust_stability_margin
from ._certificate_plot import draw_value_set, plot_margin_curve, value_set
from ._subdivision import MAX_BOXES, TIME_LIMIT

__all__ = ["CertifyReport", "JsonReport", "certify_designs", "proved_gains", "require_box",
           "witness_text"]


class JsonReport:
    """What the reports share: ``to_dict()`` written as JSON."""

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - every report defines it
        raise NotImplementedError

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON.

        Parameters
        ----------
        path : str or Path

        Returns
        -------
        Path
        """
        path = Path(path)
        # strict JSON: a non-finite number (an upper end without a witness) is written null
        path.write_text(strict_dumps(self.to_dict(), indent=2))
        return path


def require_box(key: str, scn: Scenario) -> None:
    """Refuse a design without a box (there is nothing to certify).

    Parameters
    ----------
    key : str
        The design's id, named in the message.
    scn : Scenario

    Raises
    ------
    ParameterError
        When ``scn.box`` is None.
    """
    if scn.box is None:
        raise ParameterError(invalid(f"designs[{key!r}].box", None, "is missing",
                                     "give the scenario a box (the uncertainty set)"))


def witness_text(cert: CertificateResult) -> str:
    """The certificate's witness in words: its point, and what proves it unstable.

    ``q3 = -0.926245, q2 = -1.77874, ... (a zero proved within 4e-09 of 8.497e-07 +
    4.0872j)``; the text after ``witness:`` in ``quietloop certify``'s printout.

    Parameters
    ----------
    cert : CertificateResult

    Returns
    -------
    str
        Empty when the certificate has no witness.
    """
    if cert.witness is None:
        return ""
    wit = cert.witness
    where = ", ".join(f"{n} = {v:.6g}" for n, v in wit.params.items())
    if wit.abscissa is not None:
        why = f" (abscissa {wit.abscissa:.4g} 1/s)"
    elif wit.root is not None and wit.proved:
        why = (f" (a zero proved within {wit.root_radius:.1g} of "
               f"{wit.root.real:.4g} + {wit.root.imag:.5g}j)")
    elif wit.proved:
        why = " (zeros right of the line proved by the argument principle)"
    else:
        why = ""
    return where + why


@dataclass(frozen=True)
class CertifyReport(JsonReport):
    """Certificates of several designs."""

    certificates: dict[str, CertificateResult]
    labels: dict[str, str]
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    band: tuple[float, float] | None = None

    @property
    def verdict(self) -> str:
        """The verdict of the whole set, what ``quietloop certify``'s exit status tells.

        ``"unstable"`` when any design is (a witness in its box); else ``"inconclusive"``
        when any design is neither proved nor refuted; else ``"robustly stable"`` (every
        design proved).
        """
        verdicts = {c.verdict for c in self.certificates.values()}
        if "unstable" in verdicts:
            return "unstable"
        if verdicts - {"robustly stable"}:
            return "inconclusive"
        return "robustly stable"

    def to_dict(self) -> dict[str, Any]:
        """``{"verdict", "designs": {id: {"label", "certificate", "gains"?}}}``.

        ``verdict`` is :attr:`verdict`.  With a band, ``gains`` holds per output
        ``{lower, upper, omega, params, certified}``: ``upper`` a proved bound of the worst
        ``|w -> output|`` over the box and the band, ``lower`` attained at ``omega`` and
        ``params``.
        """
        out: dict[str, Any] = {"verdict": self.verdict, "designs": {}}
        for k, c in self.certificates.items():
            entry: dict[str, Any] = {"label": self.labels[k], "certificate": c.to_dict()}
            if k in self.gains:
                entry["gains"] = self.gains[k]
                entry["band"] = list(self.band) if self.band else None
            out["designs"][k] = entry
        return out

    def _gain_line(self, cert: CertificateResult, output: str, g: dict[str, Any]) -> str:
        """One proved gain in words (its error, when it could not be computed)."""
        if "error" in g:
            return f"|w -> {output}| over the box and {self.band}: {g['error']}"
        # a bound on |n/d| on the axis is a noise gain only for a family proved stable
        if not cert.robust:
            proved = (f"not a noise gain: the family is {cert.verdict}, so |n/d| <= "
                      f"{g['upper']:.6g} on the axis bounds no steady state")
        elif g["certified"]:
            proved = f"proved <= {g['upper']:.6g}"
        else:
            proved = "upper bound not proved"
        return (f"worst |w -> {output}| over the box and {self.band[0]:g}-{self.band[1]:g} "
                f"rad/s: {g['lower']:.6g} at {g['omega']:.6g} rad/s ({proved})")

    def design_lines(self, key: str) -> list[str]:
        """The lines of one design in :meth:`format`, without their indent.

        Parameters
        ----------
        key : str
            The design's id.

        Returns
        -------
        list of str
            The certificate's message, its method, each proved gain, and the witness when
            there is one (``"witness: ..."``, :func:`witness_text`).
        """
        c = self.certificates[key]
        lines = [c.message, f"method: {c.method}; Omega = {c.omega_cutoff:.5g} rad/s, "
                            f"{c.intervals} intervals, {c.seconds:.2f} s"]
        lines += [self._gain_line(c, o, g) for o, g in self.gains.get(key, {}).items()]
        if c.witness is not None:
            lines.append(f"witness: {witness_text(c)}")
        return lines

    def format(self) -> str:
        """Text report, one block per design."""
        lines = []
        for k in self.certificates:
            lines.append(f"[{k}] {self.labels[k]}")
            lines += [f"  {line}" for line in self.design_lines(k)]
            lines.append("")
        return "\n".join(lines)

    def figure(self) -> Any:
        """``certificate.png``: per design, m*(omega) and the value set at the critical frequency."""
        import matplotlib.figure

        n = len(self.certificates)
        fig = matplotlib.figure.Figure(figsize=(12, 3.0 * n), constrained_layout=True)
        axes = fig.subplots(n, 2, squeeze=False, gridspec_kw={"width_ratios": [2.4, 1]})
        for row, (k, c) in enumerate(self.certificates.items()):
            plot_margin_curve(c, ax=axes[row, 0])
            axes[row, 0].set_title(f"{k}: {c.verdict}, m* in [{c.margin[0]:.4g}, "
                                   f"{c.margin[1]:.4g}]", fontsize="small")
            _value_set_panel(axes[row, 1], c)
        fig.suptitle("Certified stability over the box: the design holds while the origin stays "
                     "outside every value set (m* > 1)", fontsize="medium")
        return fig


def _value_set_panel(ax: Any, c: CertificateResult) -> None:
    """The value set at the critical frequency, at scale 1 and at the margin's lower bound."""
    fam = c.family
    if fam is None or not np.isfinite(c.critical_omega) or not len(fam.generators):
        ax.text(0.5, 0.5, "the nominal member is already unstable:\nno margin to draw",
                ha="center", va="center", transform=ax.transAxes, fontsize="small")
        ax.set_axis_off()
        return
    w = c.critical_omega
    ref = abs(fam.evaluate(np.array([complex(-c.beta, w)]))["c"][0]) or 1.0
    for m, colour, label in ((1.0, "C0", "box (m = 1)"),
                             (min(c.margin[0], 50.0), "C2", "m = lower bound")):
        if m <= 0:
            continue
        draw_value_set(ax, value_set(fam, w, m, c.beta) / ref, colour, label)
    ax.plot([0], [0], "r+", ms=12, mew=2, label="origin")
    ax.set_title(f"value set at {w:.4g} rad/s (scaled by |chi_nom|)", fontsize="small")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")


def certify_designs(designs: dict[str, Scenario], *, beta: float = 0.0, scaling: str = "nominal",
                    slack: float = M_SLACK, band: tuple[float, float] | None = None,
                    max_boxes: int = MAX_BOXES, time_limit: float = TIME_LIMIT,
                    progress: bool = False) -> CertifyReport:
    """Certificates of designs, each over its box (and proved band gains with ``band``).

    Parameters
    ----------
    designs : dict of str to Scenario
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
        (:func:`proved_gains`).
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
        For a design without a box, or a bad ``beta``, ``scaling``, ``slack`` or ``band``.
    DelayStructureError
        For a controller outside the certificate's conditions.
    """
    band = None if band is None else check_band(band)
    certs, labels, gains = {}, {}, {}
    for key, scn in designs.items():
        require_box(key, scn)
        certs[key] = robust_stability_margin(scn.box, scn.law, beta=beta, scaling=scaling,
                                             slack=slack, max_boxes=max_boxes,
                                             time_limit=time_limit, progress=progress)
        labels[key] = scn.description
        if band is not None:
            gains[key] = proved_gains(scn, band)
    return CertifyReport(certs, labels, gains, band)


def proved_gains(scn: Scenario, band: tuple[float, float]) -> dict[str, Any]:
    """Per output, the worst ``|w -> output|`` over the box and the band, with a proved upper bound.

    Parameters
    ----------
    scn : Scenario
        The design, with its box.
    band : (float, float)
        The noise band, rad/s.

    Returns
    -------
    dict of str to dict
        Per output ``z_i``, ``e_i``, ``u``: ``{"lower", "upper", "omega", "params",
        "certified"}``, or ``{"error"}`` for a box the gain is not affine on (no exact worst
        case).
    """
    g = scn.plant.gamma
    out: dict[str, Any] = {}
    for o in summary_outputs(g):
        try:
            wc = worst_case_gain(scn.box, scn.law, o, "w", band, rigorous=True)
        except ParameterError as exc:  # a box the gain is not affine on: no exact worst case
            out[o] = {"error": str(exc)}
            continue
        out[o] = {"lower": wc.gain, "upper": wc.upper, "omega": wc.omega, "params": wc.params,
                  "certified": wc.certified}
    return out
