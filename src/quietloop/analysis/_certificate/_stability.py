"""The one stability verdict of quietloop: certified rightmost roots, one tolerance.

Every decision "is this loop stable" in the package (reproduce, the command
line, campaigns, the batch) goes through :func:`loop_stability` or its
vectorised form :func:`points_stability`.  The verdict is spectral: a retarded
loop is exponentially stable exactly when every characteristic root has a
negative real part, and :func:`~quietloop.analysis._characteristic._roots.spectral_abscissa`
certifies the rightmost one (delays exact; Newton-refined roots with a
backward error bound and a norm bound excluding roots further right).

A simulated envelope is *not* a verdict: a mode growing at 1e-3 1/s is
invisible under a forced response in a 20 s run.  Growth rates measured from
runs stay available as measurements (:class:`~quietloop.simulation.RunSummary`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..._errors import ParameterError, QuietloopError, invalid
from ..._model import OutputFeedback, ParameterBox, closed_loop
from ..._systems import DelaySystem
from .._characteristic._roots import STABILITY_TOL, RootSearchError, spectral_abscissa

__all__ = ["STABILITY_TOL", "StabilityResult", "loop_stability", "points_stability"]


@dataclass(frozen=True)
class StabilityResult:
    """Outcome of :func:`loop_stability`.

    Attributes
    ----------
    stable : bool
        True only when the abscissa is certified and below ``-STABILITY_TOL``.
    abscissa : float
        Rightmost real part of the characteristic roots, 1/s (``-inf`` for a
        loop without states, ``inf`` where the plant is invalid); NaN when the
        search failed (its uncertified estimate is in ``message`` only) and for
        argument-principle verdicts.
    certified : bool
        False when the root search could not certify the rightmost root; then
        ``stable`` and ``unstable`` are both False: the verdict is unknown.
    method : str
        ``"spectral"`` (rightmost roots) or ``"argument principle"``.
    message : str
        The verdict in one sentence.
    proved : bool
        True when the verdict is a proof: an argument-principle count (its rounding bounded),
        or, for an unstable spectral verdict reached through :func:`points_stability`, a root
        right of the axis proved in ball arithmetic (Krawczyk, on the member's exact
        characteristic function).  A spectral verdict is otherwise *numerical*: collocation,
        Newton with a backward-error bound and a norm bound on the rest, not a proof
        (``certified`` says only that those numerical checks passed).
    """

    stable: bool
    abscissa: float
    certified: bool
    method: str = "spectral"
    message: str = ""
    proved: bool = False

    @property
    def unstable(self) -> bool:
        """True when a root is certified to lie right of the axis.

        Spectral verdicts: the certified abscissa exceeds ``+STABILITY_TOL``; argument-principle
        verdicts: a certified nonzero count of roots with ``Re > 0``.
        """
        if self.method == "argument principle":
            return self.certified and not self.stable
        return self.certified and self.abscissa > STABILITY_TOL

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"stable": self.stable, "abscissa": self.abscissa, "certified": self.certified,
                "method": self.method, "message": self.message, "proved": self.proved}


def _verdict(abscissa: float, certified: bool, why: str = "") -> StabilityResult:
    if not certified:  # an uncertified estimate decides nothing: it is not the abscissa
        return StabilityResult(False, float("nan"), False,
                                message=f"unknown: the root search failed ({why}); its uncertified "
                                f"estimate of the abscissa was {abscissa:.6g} 1/s")
    if abscissa < -STABILITY_TOL:
        text = f"stable: spectral abscissa {abscissa:.6g} 1/s (numerical roots, not a proof)"
    elif abscissa > STABILITY_TOL:
        text = f"unstable: spectral abscissa {abscissa:.6g} 1/s (numerical roots)"
    else:
        text = (f"marginal: spectral abscissa {abscissa:.3g} 1/s is within {STABILITY_TOL:g} "
                "of the imaginary axis")
    return StabilityResult(abscissa < -STABILITY_TOL, float(abscissa), True, message=text)


def loop_stability(loop: DelaySystem) -> StabilityResult:
    """Decide whether a closed loop is exponentially stable (the package's one verdict).

    Parameters
    ----------
    loop : DelaySystem
        A retarded loop (``D22 = 0``), e.g. ``Scenario.loop()`` or
        :func:`quietloop._model._control.closed_loop`.

    Returns
    -------
    StabilityResult
        ``stable`` is True only for a certified abscissa below
        ``-STABILITY_TOL``.

    Raises
    ------
    ParameterError
        If ``loop`` is not a DelaySystem.
    DelayStructureError
        If ``D22`` is not zero.

    Examples
    --------
    ``x'(t) = -x(t - 1)`` is stable (Hayes: ``0 < b < pi/2``), ``x'(t) = -2 x(t - 1)`` is not:

    >>> import numpy as np
    >>> def dde(b):
    ...     return DelaySystem([[0.0]], np.zeros((1, 0)), np.zeros((0, 1)), B2=[[-b]], C2=[[1.0]],
    ...                        tau=[1.0])
    >>> loop_stability(dde(1.0)).stable, loop_stability(dde(2.0)).unstable
    (True, True)
    """
    if not isinstance(loop, DelaySystem):
        raise ParameterError(invalid("loop", type(loop).__name__, "is not a DelaySystem",
                                     "pass Scenario.loop() or closed_loop(plant, law)"))
    try:
        abscissa = spectral_abscissa(loop)
    except RootSearchError as exc:
        spec = exc.spectrum
        return _verdict(float(spec.abscissa) if spec is not None else float("nan"), False,
                        str(exc).split(".")[0])
    return _verdict(abscissa, True)


def points_stability(box: ParameterBox, law: OutputFeedback, points: Any,
                     verdict: Callable[[DelaySystem], StabilityResult] | None = None
                     ) -> list[StabilityResult]:
    """The verdict at each point of a box, many points at once.

    By default the argument principle with an explicit derivative bound
    (:func:`~quietloop.analysis._certificate._argument.certified_points`) decides every point
    it can, a few milliseconds a point; the points it leaves undecided, and
    families it does not cover (a controller whose delays feed its states, or
    ``k`` and ``r_i`` uncertain together), go to :func:`loop_stability`.

    Parameters
    ----------
    box : ParameterBox
        The uncertainty box.
    law : OutputFeedback
        The control law.
    points : array_like, shape (P, p)
        Parameter points in ``box.names`` order.
    verdict : callable, optional
        Apply this verdict to each loop instead (e.g. :func:`loop_stability`
        for the rightmost roots everywhere).

    Returns
    -------
    list of StabilityResult
        One per point; where the plant is invalid (e.g. R not Hurwitz) the
        verdict is unstable with abscissa ``inf``.  Points decided by the
        argument principle have ``method="argument principle"`` and NaN abscissa.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    fast = None
    if verdict is None:
        from ..._errors import DelayStructureError
        from ._argument import certified_points

        try:
            fast = certified_points(box, law, pts)
        except (DelayStructureError, ParameterError, ValueError):
            fast = None
    out = []
    prover: list = []  # the family and the members' evaluator, built once, at the first need
    valid = box.valid_points(pts)  # on the whole array: no plant is built where none is needed
    for k, p in enumerate(pts):
        plant = None
        if not valid[k] or fast is None or not fast.certified[k]:
            try:
                plant = box.plant_at(p)
            except QuietloopError as exc:
                out.append(StabilityResult(False, float("inf"), True,
                                           message=f"invalid plant: {exc}"))
                continue
        if fast is not None and fast.certified[k]:
            zeros = int(fast.zeros[k])
            text = ("stable: no root in Re >= 0 (argument principle, certified)" if zeros == 0
                    else f"unstable: {zeros} root(s) in Re > 0 (argument principle, certified)")
            out.append(StabilityResult(zeros == 0, float("nan"), True,
                                        method="argument principle", message=text, proved=True))
            continue
        res = (verdict or loop_stability)(closed_loop(plant, law))
        out.append(_proved_unstable(box, law, p, res, prover) if res.unstable else res)
    return out


def _proved_unstable(box: ParameterBox, law: OutputFeedback, point: np.ndarray,
                     res: StabilityResult, prover: list) -> StabilityResult:
    """``res`` with its rightmost root proved right of the axis where Krawczyk's test succeeds.

    The numerical abscissa locates the root (the deepest dip of ``|chi|`` just left of it,
    Newton); the proof is on the member's exact characteristic function
    (:mod:`~quietloop.analysis._certificate._member_search`).  ``prover`` keeps the box's family and the
    members' evaluator for the next point of the same call (empty: build them).
    """
    from .._characteristic._family import characteristic_family
    from ._member_search import member_values, prove_member_root

    try:
        if not prover:
            prover.extend((characteristic_family(box, law), member_values(box, law)))
        fam, members = prover
        root = prove_member_root(box, members, point, res.abscissa, fam)
    except (ParameterError, QuietloopError, ValueError):
        return res
    if root is None or not root[0].real - root[1] > 0:  # proved, and right of the axis
        return res
    s, r = root
    return replace(res, proved=True, message=f"unstable: a root proved within {r:.1g} of "
                   f"{s.real:.6g}{s.imag:+.6g}j (ball arithmetic)")
