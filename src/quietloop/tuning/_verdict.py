"""What one line of a spec is known to be: met, violated or undecided, and why.

The tuner believes only proofs.  A line tested by the certificate is

* ``"met"`` when the certificate proves it: the verdict ``"robustly stable"`` at the shift
  ``beta_min`` (or a certified lower end of ``beta*`` at or above ``beta_min``; for a gain, a
  proved upper bound at or below the limit);
* ``"violated"`` when a witness shows it: the verdict ``"unstable"`` with its witness (a box
  member with a root right of ``-beta_min``), or a witness of the decay rate below
  ``beta_min``; for a gain, the gain attained at a point above the limit;
* ``"undecided"`` otherwise, with the certificate's reason.  An inconclusive certificate is
  never read as a violation, nor as a success.

The helpers here also format brackets defensively (an interval whose lower end exceeds its
upper end is never printed: the known end is, with the reason) and make a result strict JSON
(no NaN or Infinity: ``null``, with the reason beside it where one is known).
"""

from __future__ import annotations

import math
from typing import Any

from ..analysis import Witness

__all__ = ["MET", "OUTCOMES", "UNDECIDED", "VIOLATED", "bracket_text", "decay_bracket_text",
           "decay_verdict", "gain_verdict", "witness_text"]

MET, VIOLATED, UNDECIDED = "met", "violated", "undecided"
#: every outcome of a line, best first
OUTCOMES = (MET, VIOLATED, UNDECIDED)


def witness_text(witness: Witness | None) -> str:
    """A witness of the certificate in words: its box point and its root (or abscissa).

    Parameters
    ----------
    witness : Witness or None
        As in :class:`~quietloop.analysis.CertificateResult`; one whose ``params`` are empty
        (a float stand-in that knows the scale, not the point) is named by its scale.

    Returns
    -------
    str
        E.g. ``"witness q3 = -1, q1 = 3 (root at -0.01 + 1.2j)"``; ``"no witness"`` for None.
    """
    if witness is None:
        return "no witness"
    where = (", ".join(f"{k} = {v:.6g}" for k, v in witness.params.items())
             if witness.params else f"scale {witness.scale:.6g}")
    if witness.root is not None:
        re, im = witness.root.real, witness.root.imag
        return f"witness {where} (root at {re:.6g} {'+' if im >= 0 else '-'} {abs(im):.6g}j)"
    if witness.finite_abscissa:
        return f"witness {where} (spectral abscissa {witness.abscissa:.6g} 1/s)"
    return f"witness {where}"


def _reason(cert: Any, default: str) -> str:
    text = str(getattr(cert, "reason", "") or "")
    return text or default


def decay_verdict(cert: Any, beta: float) -> tuple[str, str]:
    """The line "every member decays at ``beta`` or faster" from a rigorous certificate at ``beta``.

    Parameters
    ----------
    cert : CertificateResult
        Of :func:`~quietloop.analysis.robust_stability_margin` at the shift ``beta`` (any object
        with ``verdict``, ``margin`` and optionally ``witness``, ``decay_rate``, ``reason``).
    beta : float
        The required decay rate ``beta_min`` (0: robust stability), 1/s.

    Returns
    -------
    (str, str)
        The outcome (:data:`MET`, :data:`VIOLATED` or :data:`UNDECIDED`) and what it rests on:
        empty for a proof, the witness for a violation, the reason for an undecided line.
    """
    dec = getattr(cert, "decay_rate", None)
    if cert.verdict == "robustly stable":
        return MET, ""
    if dec is not None and bool(getattr(dec, "certified", False)) and float(dec.lower) >= beta:
        return MET, f"certified beta* >= {float(dec.lower):.6g} 1/s"
    wit = getattr(cert, "witness", None)
    if cert.verdict == "unstable" and wit is not None:
        return VIOLATED, witness_text(wit)
    dwit = getattr(dec, "witness", None) if dec is not None else None
    if dwit is not None and float(dec.upper) < beta:
        return VIOLATED, f"beta* <= {float(dec.upper):.6g} 1/s by the {witness_text(dwit)}"
    default = ("the certificate says unstable but names no witness" if cert.verdict == "unstable"
               else f"the certificate is {cert.verdict}")
    lo, hi = (float(x) for x in cert.margin)
    return UNDECIDED, f"{_reason(cert, default)}; {bracket_text('m*', lo, hi)}"


def gain_verdict(value: float, limit: float, proof: Any) -> tuple[str, str]:
    """The line ``gain <= limit`` from the float worst case and the certifier's proof attempt.

    Parameters
    ----------
    value : float
        The gain attained (a float evaluation at the worst point found: a lower bound of the
        worst case, up to rounding).
    limit : float
        The bound.
    proof : WorstCaseGainResult
        With ``certified`` and ``upper`` (a proved upper bound when certified).

    Returns
    -------
    (str, str)
        Outcome and reason, as for :func:`decay_verdict`.
    """
    upper = float(proof.upper) if proof.certified else math.inf
    if proof.certified and upper <= limit:
        return MET, ""
    if math.isfinite(value) and value > limit:
        return VIOLATED, f"attained {value:.6g} > {limit:.6g} (float evaluation)"
    if not math.isfinite(value):
        return UNDECIDED, "the gain could not be evaluated (not finite)"
    if proof.certified:
        return UNDECIDED, (f"the proved upper bound {upper:.6g} exceeds the limit; the gain attained "
                           f"is {value:.6g}")
    return UNDECIDED, f"no upper bound could be proved; the gain attained is {value:.6g}"


def _num(x: float) -> str:
    return f"{x:.5g}"


def bracket_text(name: str, lower: float | None, upper: float | None, unit: str = "",
                 lower_proved: bool = True, reason: str = "") -> str:
    """``name in [lower, upper]`` in words, never an interval whose lower end exceeds the upper.

    Parameters
    ----------
    name : str
        E.g. ``"m*"`` or ``"beta*"``.
    lower, upper : float or None
        The ends (``upper`` from a witness, ``inf`` or None when there is none).
    unit : str, optional
        Appended to the numbers, e.g. ``" 1/s"``.
    lower_proved : bool, optional
        Whether ``lower`` is proved (else a float estimate, and the text says so).
    reason : str, optional
        Why the lower end is not proved (or why the ends cross).

    Returns
    -------
    str
        ``"beta* in [0.1, 0.2] 1/s"``, ``"m* >= 1.07 (no witness)"``, or, when the ends cross,
        the end that is known (the proved lower end, else the witness's upper end) with the
        reason.
    """
    def fin(x: float | None) -> bool:
        return x is not None and math.isfinite(x)

    why = f": {reason}" if reason else ""
    est = "" if lower_proved else " (lower end a float estimate, not proved)"
    if fin(lower) and fin(upper) and lower > upper:  # type: ignore[operator]
        if lower_proved:
            return (f"{name} >= {_num(lower)}{unit} (proved; the witness's end crosses it and is "
                    f"not shown{why})")
        return (f"{name} <= {_num(upper)}{unit} (witness; lower end unknown: its float estimate "
                f"lies above the witness{why})")
    if fin(lower) and fin(upper):
        return f"{name} in [{_num(lower)}, {_num(upper)}]{unit}{est}{why if est else ''}"
    if fin(lower):
        return f"{name} >= {_num(lower)}{unit} (no witness){est}{why if est else ''}"
    if fin(upper):
        return f"{name} <= {_num(upper)}{unit} (witness; no lower end{why})"
    return f"{name} unknown{why}"


def decay_bracket_text(row: dict[str, Any]) -> str:
    """The decay-rate bracket of a :func:`~quietloop.tuning._table.design_report` row, defensively.

    Parameters
    ----------
    row : dict
        With ``decay_rate`` ([lower, upper] or None), ``decay_rate_certified`` and
        ``decay_rate_reason``.

    Returns
    -------
    str
    """
    dec = row.get("decay_rate")
    if not dec:
        return "beta* not computed"
    lo, hi = (None if v is None else float(v) for v in dec)
    return bracket_text("beta*", lo, hi, " 1/s", lower_proved=row.get("decay_rate_certified") is not False,
                        reason=str(row.get("decay_rate_reason") or ""))


