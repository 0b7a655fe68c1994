"""Certified design margins: the largest h, mu, alpha, sigma_j, ... keeping m* >= 1.

The search follows the float estimate of the stability margin ``m*`` as the
parameter moves from its design value (geometric steps, then bisection), and
then proves the result:

* ``lower`` is a value at which the certificate (ball arithmetic, see
  :mod:`~quietloop.analysis._certificate._certificate`) proves ``m* > 1``: the family is
  robustly stable over the whole box there;
* ``upper`` is a value at which a member of the box (the witness) has a root
  right of the axis: confirmed by its certified rightmost roots when a root
  function is given (``upper_confirmed``), else only the float estimate of the
  crossing, and labelled so.

Between them lies the crossing, found by a float bisection.  For ``h`` and ``mu``
:func:`certified_margin` then proves the whole interval from the design value to ``lower``
(:mod:`~quietloop.analysis._certificate._interval_parameter`: ``h`` or ``mu`` an interval variable of the
family): every value of :attr:`MarginResult.interval_proved` gives a loop robustly stable over
the box.  Where the design itself is unstable (the search went down from it) the interval runs
from the search's stable scan value ``design / 1.5^k`` up to ``lower``.  Without that proof
(``interval=False``, or another parameter) only the one value ``lower`` is proved;
:func:`margin_sweep` gives ``m*`` and ``beta*`` over a range so a second crossing can be seen.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._model import OutputFeedback, ParameterBox
from .._characteristic._exclusion import decay_bounds, margin_bounds, prove
from .._characteristic._family import CharacteristicFamily, characteristic_family
from ._interval_parameter import interval_proof_covers, prove_parameter_interval
from ._witness import Witness, witness_or_none

__all__ = ["MarginResult", "certified_margin", "largest_certified", "law_with",
           "margin_sweep", "tunable_parameters"]


def tunable_parameters(law: OutputFeedback) -> list[str]:
    """Names :func:`law_with` accepts for this law (``sigma1..`` are 1-based, as in (3)).

    Parameters
    ----------
    law : OutputFeedback

    Returns
    -------
    list of str
        ``"alpha"``, then the estimator's
        :meth:`~quietloop.estimators.Estimator.margin_parameters` (its scalar tunables: ``"h"``
        of the delayed differences, ``"ell"`` of the observers), then ``"mu"`` and
        ``"sigma1"..`` with a filter.
    """
    names = ["alpha", *law.estimator.margin_parameters()]
    if law.filter is not None:
        names += ["mu"] + [f"sigma{j + 1}" for j in range(law.filter.r)]
    return names


def _require_parameter(law: OutputFeedback, parameter: str) -> None:
    names = tunable_parameters(law)
    if parameter not in names:
        raise ParameterError(invalid("parameter", parameter, "is not a parameter of this design",
                                     f"use one of {names}"))


def law_with(law: OutputFeedback, parameter: str, value: float) -> OutputFeedback:
    """The same law with one design parameter changed.

    Parameters
    ----------
    law : OutputFeedback
    parameter : str
        One of :func:`tunable_parameters` (``alpha``, ``h``, ``ell``, ``mu``, ``sigma<j>``).
    value : float

    Returns
    -------
    OutputFeedback

    Raises
    ------
    ParameterError
        If the law has no such parameter.
    """
    _require_parameter(law, parameter)
    v = float(value)
    if parameter == "alpha":
        return replace(law, alpha=v)
    if parameter in law.estimator.margin_parameters():
        return replace(law, estimator=law.estimator.with_parameters(**{parameter: v}))
    if parameter == "mu":
        return replace(law, filter=replace(law.filter, mu=v))
    j = int(parameter[5:]) - 1
    sigma = list(law.filter.sigma)
    sigma[j] = v
    return replace(law, filter=replace(law.filter, sigma=tuple(sigma)))


@dataclass(frozen=True)
class MarginResult:
    """Largest value of a design parameter for which the whole box stays stable.

    Attributes
    ----------
    parameter : str
    design_value : float
    lower : float or None
        Proved robustly stable at this value (None: not even at the design value's
        lower scan limit).
    upper : float
        The float estimate puts the crossing below this value (``inf``: none up to
        ``limit``); with :attr:`upper_confirmed` a witness in the box is unstable there.
    certified : bool
        True when ``lower`` carries a proof (False for ``rigorous=False``).
    upper_confirmed : bool
        True when the witness at ``upper`` lies in the box and its certified rightmost
        root is right of the axis.
    limit : float
        Largest value tried.
    curve : list of (float, float)
        (value, float estimate of m*) for every value evaluated.
    witness : Witness or None
        The witness at ``upper`` (its :attr:`~Witness.abscissa` the confirming roots' where
        they were computed).
    seconds : float
    sweep : list of dict
        Optional :func:`margin_sweep` rows (m* and beta* over a range), for the figure.
    interval_requested : (float, float) or None
        The interval a proof of every value is to cover: from the design value to ``lower``,
        or, when the design itself is unstable (the search went down from it), from the
        search's stable scan value to ``lower``.  :func:`certified_margin` proves it for ``h``
        and ``mu``; what was proved is :attr:`interval_proved` (None for
        :func:`largest_certified` alone, which proves ``lower`` only).
    interval_proved : (float, float) or None
        Every value of it gives a loop robustly stable over the whole box (a proof, see
        :mod:`~quietloop.analysis._certificate._interval_parameter`); None when no interval was proved or
        none was asked for.
    interval_proof : dict or None
        The interval proof's record (:meth:`~._interval_parameter.IntervalProof.to_dict`).
    """

    parameter: str
    design_value: float
    lower: float | None
    upper: float
    certified: bool
    limit: float
    curve: list[tuple[float, float]] = field(default_factory=list)
    witness: Witness | None = None
    seconds: float = 0.0
    sweep: list[dict[str, float]] = field(default_factory=list)
    upper_confirmed: bool = False
    interval_requested: tuple[float, float] | None = None
    interval_proved: tuple[float, float] | None = None
    interval_proof: dict | None = None

    @property
    def interval_complete(self) -> bool:
        """True when every value of :attr:`interval_requested` is proved."""
        return bool(self.interval_proof and self.interval_proof["complete"])

    @property
    def interval_text(self) -> str:
        """What the interval proof proved, in words ('' when none was asked for)."""
        if self.interval_requested is None or self.interval_proof is None:
            return ""
        lo, hi = self.interval_requested
        if self.interval_complete:
            return (f"every {self.parameter} in [{lo:.4g}, {hi:.4g}] proved robustly stable "
                    "over the box")
        if self.interval_proved is None:
            return (f"no {self.parameter} interval proved in [{lo:.4g}, {hi:.4g}] "
                    f"({self.interval_proof['reason']})")
        a, b = self.interval_proved
        return (f"every {self.parameter} in [{a:.4g}, {b:.4g}] proved robustly stable over the "
                f"box, of [{lo:.4g}, {hi:.4g}] asked ({self.interval_proof['reason']})")

    @property
    def upper_text(self) -> str:
        """``upper`` in words: a confirmed witness, or an estimate."""
        if not math.isfinite(self.upper):
            return "no unstable witness found"
        if self.upper_confirmed and self.witness is not None and self.witness.proved:
            return (f"a witness is unstable at {self.upper:.4g} (its zero proved in ball "
                    "arithmetic; its roots confirm it)")
        if self.upper_confirmed:
            return (f"a witness is unstable at {self.upper:.4g} (its rightmost roots, numerical, "
                    "confirm it)")
        return f"unstable at {self.upper:.4g} by the float estimate (not confirmed by roots)"

    @property
    def value(self) -> float | None:
        """The certified margin (``lower``)."""
        return self.lower

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"parameter": self.parameter, "design_value": self.design_value,
                "lower": self.lower, "upper": self.upper, "certified": self.certified,
                "upper_confirmed": self.upper_confirmed,
                "limit": self.limit, "curve": [list(c) for c in sorted(self.curve)],
                "witness": None if self.witness is None else self.witness.to_dict(),
                "seconds": self.seconds, "sweep": self.sweep,
                "interval_requested": (list(self.interval_requested)
                                       if self.interval_requested else None),
                "interval_proved": list(self.interval_proved) if self.interval_proved else None,
                "interval_proof": self.interval_proof}

    def plot(self, ax: Any = None) -> Any:
        """Estimate of ``m*`` against the parameter, the level 1 and the bounds.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new pyplot figure).

        Returns
        -------
        matplotlib Axes
        """
        if ax is None:  # pyplot, so that a notebook shows it
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6, 4))
        c = np.array(sorted(self.curve))
        ax.semilogx(c[:, 0], c[:, 1], "o", ms=3, label="m* (float estimate)")
        if self.sweep:
            sw = sorted(self.sweep, key=lambda r: r["value"])
            ax.semilogx([r["value"] for r in sw], [r["margin"] for r in sw], "-", color="C0",
                        lw=0.8)
            if all("decay_rate" in r for r in sw):
                ax2 = ax.twinx()
                ax2.semilogx([r["value"] for r in sw], [r["decay_rate"] for r in sw], "s--",
                             color="C1", ms=3, lw=0.8, label="beta* [1/s]")
                ax2.axhline(0.0, color="C1", lw=0.5, ls=":")
                ax2.set_ylabel("robust decay rate beta* [1/s]", color="C1")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axvline(self.design_value, color="C2", ls="--", label=f"design {self.design_value:g}")
        if self.interval_proved is not None:
            a, b = self.interval_proved
            ax.axvspan(a, b, color="C3", alpha=0.12, lw=0,
                       label=f"every {self.parameter} proved" + ("" if self.interval_complete
                                                                 else " (part)"))
        if self.lower is not None:
            ax.axvline(self.lower, color="C3", ls=":",
                       label=f"certified {self.parameter} <= {self.lower:.4g}")
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(self.parameter)
        ax.set_ylabel("stability margin m*")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax


def _estimate(fam: CharacteristicFamily) -> tuple[float, dict]:
    core = margin_bounds(fam, 0.0, rigorous=False, slack=1e-9)
    return core["estimate"], core


def largest_certified(build: Callable[[float], CharacteristicFamily], design: float, *,
                      parameter: str = "value", limit: float | None = None,
                      floor: float | None = None, growth: float = 1.5, rtol: float = 1e-4,
                      slack: float = 1e-3, rigorous: bool = True,
                      abscissa: Callable[[float, dict], float] | None = None) -> MarginResult:
    """Largest parameter value with a certified ``m* > 1``, for any family builder.

    Parameters
    ----------
    build : callable
        ``value -> CharacteristicFamily``.
    design : float
        Starting value (> 0).
    parameter : str
        Name used in the result.
    limit, floor : float, optional
        Scan range; default ``design * 1e3`` and ``design * 1e-3``.
    growth : float
        Factor of the geometric scan.
    rtol : float
        Relative width of the final brackets.
    slack : float
        The proof is made where the estimate of m* is at least ``1 + 2 slack``.
    rigorous : bool
        Prove the lower bound.
    abscissa : callable, optional
        ``(value, params) -> certified spectral abscissa`` (NaN when the roots cannot be
        certified) of the member ``params`` at parameter ``value``: confirms the witness.

    Returns
    -------
    MarginResult
    """
    start = time.perf_counter()
    limit = design * 1e3 if limit is None else limit
    floor = design * 1e-3 if floor is None else floor
    curve: dict[float, float] = {}

    def m_of(v: float) -> float:
        if v not in curve:
            curve[v] = _estimate(build(v))[0]
        return curve[v]

    scanned: list[float] = []

    def crossing(level: float) -> tuple[float | None, float]:
        """(value with m* > level, value with m* <= level) around the first crossing; the scan's
        last stable value (before the bisection) goes to ``scanned``."""
        v = design
        if m_of(v) > level:
            good, bad = v, math.inf
            while v < limit:
                v = min(v * growth, limit)
                if m_of(v) <= level:
                    bad = v
                    break
                good = v
        else:
            good, bad = None, v
            while v > floor:
                v = max(v / growth, floor)
                if m_of(v) > level:
                    good = v
                    break
                bad = v
            if good is None:
                return None, bad
        scanned.append(good)
        if math.isfinite(bad):
            while bad - good > rtol * good:
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if m_of(mid) > level else (good, mid)
        return good, bad

    lower, _ = crossing(1.0 + 2 * slack)
    anchor = scanned[0] if scanned else None
    _, upper = crossing(1.0)
    certified = False
    if lower is not None and rigorous:
        fam = build(lower)
        est = m_of(lower)
        certified = prove(fam, est * (1 - slack), 0.0)["ok"] and est * (1 - slack) > 1
        if not certified:
            lower = None
    witness, confirmed = None, False
    if math.isfinite(upper):
        core = margin_bounds(build(upper), 0.0, rigorous=False, slack=slack)
        witness = witness_or_none(core["witness"])
        # a witness confirms "unstable at upper" only inside the box (scale <= 1) and with a
        # certified root right of the axis
        if witness is not None and abscissa is not None and witness.scale <= 1.0:
            a = abscissa(upper, witness.params)
            witness = replace(witness, abscissa=a)
            confirmed = bool(a > 0)
    requested = None
    if lower is not None and certified:
        requested = (design, lower) if lower >= design else (min(anchor, lower), lower)
    return MarginResult(parameter=parameter, design_value=design, lower=lower, upper=upper,
                        certified=certified, limit=limit, curve=sorted(curve.items()),
                        witness=witness, seconds=time.perf_counter() - start,
                        upper_confirmed=confirmed, interval_requested=requested)


def certified_margin(box: ParameterBox, law: OutputFeedback, parameter: str, *,
                     limit: float | None = None, rtol: float = 1e-4, slack: float = 1e-3,
                     rigorous: bool = True, scaling: str = "nominal", interval: bool = True,
                     interval_pieces: int = 200,
                     interval_time_limit: float | None = 60.0) -> MarginResult:
    """Largest value of ``parameter`` (from the design value up) with a certified ``m* > 1``,
    and, for ``h`` and ``mu``, the proof that every value from the design to it is stable.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    parameter : str
        One of :func:`tunable_parameters`, e.g. ``"h"`` or ``"mu"``.
    limit : float, optional
        Largest value tried (default 1000 times the design value).
    rtol, slack, rigorous
        As in :func:`largest_certified`.
    scaling : {"nominal", "center"}
    interval : bool
        For ``h`` and ``mu`` (with the delayed differences, and an affine box), prove every
        value of :attr:`MarginResult.interval_requested`
        (:func:`~quietloop.analysis._certificate._interval_parameter.prove_parameter_interval`; about a second
        for the paper's designs).  Ignored for the other parameters.
    interval_pieces, interval_time_limit
        The interval proof's budget: pieces tried, and seconds after which no new piece is
        started (None: no limit).  When it runs out, the part proved is kept and says so.

    Returns
    -------
    MarginResult

    Raises
    ------
    ParameterError
        If the law has no such parameter.
    """
    _require_parameter(law, parameter)
    design = _current(law, parameter)
    from ._certificate import loop_abscissa_at

    def abscissa(value: float, params: dict) -> float:
        return loop_abscissa_at(box, law_with(law, parameter, value))(params)

    out = largest_certified(lambda v: characteristic_family(box, law_with(law, parameter, v),
                                                            scaling),
                            design, parameter=parameter, limit=limit, rtol=rtol, slack=slack,
                            rigorous=rigorous, abscissa=abscissa)
    if not (interval and out.interval_requested is not None
            and interval_proof_covers(law, parameter)):
        return replace(out, interval_requested=None)
    try:
        proof = prove_parameter_interval(box, law, parameter, *out.interval_requested,
                                         max_pieces=interval_pieces,
                                         time_limit=interval_time_limit, scaling=scaling)
    except ParameterError as exc:  # a box the interval proof does not cover (non-affine)
        return replace(out, interval_proof={"complete": False, "proved": None,
                                            "reason": str(exc)})
    return replace(out, interval_proved=proof.proved, interval_proof=proof.to_dict(),
                   seconds=out.seconds + proof.seconds)


def _current(law: OutputFeedback, parameter: str) -> float:
    if parameter == "alpha":
        return law.alpha
    if parameter in law.estimator.margin_parameters():
        return float(getattr(law.estimator, parameter))
    if parameter == "mu":
        return law.filter.mu
    return law.filter.sigma[int(parameter[5:]) - 1]


def margin_sweep(box: ParameterBox, law: OutputFeedback, parameter: str,
                 values: Sequence[float], *, decay: bool = True,
                 progress: bool = False) -> list[dict[str, float]]:
    """Float estimates of ``m*`` and ``beta*`` over values of one design parameter.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    parameter : str
    values : sequence of float
    decay : bool
        Also estimate the robust decay rate.
    progress : bool
        Show a progress bar.

    Returns
    -------
    list of dict
        ``{"value", "margin", "decay_rate"}`` per value (floats, not proofs).
    """
    from ..._lib import progress_bar

    out = []
    bar = progress_bar(len(values), f"m*, beta* against {parameter}", progress)
    for v in values:
        bar.update(1)
        fam = characteristic_family(box, law_with(law, parameter, float(v)))
        row = {"value": float(v), "margin": _estimate(fam)[0]}
        if decay:
            d = decay_bounds(fam, rigorous=False, tol=1e-3)
            row["decay_rate"] = float(d["lower"])
        out.append(row)
    bar.close()
    return out
