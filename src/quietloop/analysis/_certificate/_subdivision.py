"""Deciding a nonlinear family by subdivision: branch and bound on the parameter box.

Where the parameters enter the characteristic function nonlinearly (products, powers, a
rational model multiplied through by its denominator), the value set at each frequency is
enclosed by the convex hull of Bernstein control points: a sufficient test, whose
over-estimate shrinks with the box's width.  So the box is split where the test fails:

* each piece gets its own family about its centre
  (:func:`~quietloop.analysis._characteristic._family.characteristic_family`, ``scaling="center"``) and the
  rigorous zero-exclusion test at scale 1 (:func:`~quietloop.analysis._characteristic._exclusion.prove`);
* a piece that passes is proved: no member of it has a zero on the line ``Re = -beta`` up to
  the cutoff, and the cutoff holds for every member;
* a piece whose line is proved free of zeros but whose centre has zeros right of it holds a
  proved unstable member: its centre (the zero located and proved, Krawczyk) is the witness;
* a piece that fails is split in two across the parameter that moves ``chi`` most at the
  frequency where the test failed (``|d chi / d p_i| * width_i``, floats), or the widest.

When every piece passes, the union is the whole box, which is connected, and one member (the
reference, whose zero count the first piece's proof includes) is stable: by continuity of the
zeros in the parameters and the invariant sign of the principal term, every member is stable
(Fu-Olbrot-Polis zero exclusion, piece by piece).  A budget of pieces and seconds bounds the
work; what it leaves is reported with the share of the box's volume that was proved.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._lib import progress_bar
from ..._model import OutputFeedback, ParameterBox
from .._characteristic._exclusion import FIRST_TRY_INTERVALS, prove
from .._characteristic._family import characteristic_family
from ._member_search import member_values, search_members
from ._witness import Witness

__all__ = ["SubdivisionResult", "check_budget", "sub_box", "subdivide"]

#: pieces tried by default before "inconclusive"
MAX_BOXES = 400
#: seconds the subdivision may take by default
TIME_LIMIT = 120.0


@dataclass(frozen=True)
class SubdivisionResult:
    """What the subdivision decided.

    Attributes
    ----------
    outcome : str
        ``"proved"`` (every piece passed), ``"witness"`` (a piece holds a proved unstable
        member) or ``"budget"`` (pieces or time ran out first).
    boxes : int
        Pieces tested.
    proved_boxes : int
        Pieces that passed.
    proved_fraction : float
        Share of the box's volume proved (1 when ``outcome == "proved"``).
    intervals : int
        Frequency intervals of every test together.
    seconds : float
        Wall time.
    witness : Witness or None
        The unstable member (its zero proved) when found; its scale is the piece's.
    reason : str
        Why it stopped short (empty when proved).
    """

    outcome: str
    boxes: int
    proved_boxes: int
    proved_fraction: float
    intervals: int
    seconds: float
    witness: Witness | None = None
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (strict: no NaN or infinity)."""
        return {"outcome": self.outcome, "boxes": self.boxes, "proved_boxes": self.proved_boxes,
                "proved_fraction": self.proved_fraction, "intervals": self.intervals,
                "seconds": self.seconds, "reason": self.reason}


def check_budget(max_boxes: Any, time_limit: Any) -> tuple[int, float]:
    """Validated ``(max_boxes, time_limit)``.

    Raises
    ------
    ParameterError
        For a non-integer or negative ``max_boxes``, or a non-positive ``time_limit``.
    """
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int | np.integer) or max_boxes < 0:
        raise ParameterError(invalid("max_boxes", max_boxes, "is not an integer >= 0",
                                     f"give the number of pieces to try, e.g. {MAX_BOXES} (0: no "
                                     "subdivision)"))
    try:
        limit = float(time_limit)
    except (TypeError, ValueError):
        limit = math.nan
    if not limit > 0:
        raise ParameterError(invalid("time_limit", time_limit, "is not a positive number of "
                                     "seconds", f"give e.g. {TIME_LIMIT:g}"))
    return int(max_boxes), limit


def sub_box(box: ParameterBox, lower: np.ndarray, upper: np.ndarray) -> ParameterBox:
    """The piece ``[lower, upper]`` of ``box``, its nominal point at the piece's centre."""
    centre = 0.5 * (np.asarray(lower, dtype=float) + np.asarray(upper, dtype=float))
    intervals = {nm: (float(a), float(b)) for nm, a, b in zip(box.names, lower, upper, strict=True)}
    if box.model is None:
        return ParameterBox(box.plant_at(centre), intervals)
    nominal = {**box.nominal, **dict(zip(box.names, centre.tolist(), strict=True))}
    return ParameterBox(box.model.at(nominal), intervals, model=box.model, nominal=nominal)


def _split_axis(box: ParameterBox, law: OutputFeedback, piece: ParameterBox, omega: float | None,
                beta: float) -> int:
    """The parameter to split: the one moving ``chi`` most at ``omega``, else the widest."""
    width = piece.upper - piece.lower
    rel = width / np.maximum(box.upper - box.lower, 1e-300)
    if omega is None or not math.isfinite(omega):
        return int(np.argmax(rel))
    members = member_values(piece, law)
    centre = 0.5 * (piece.lower + piece.upper)
    s = np.array([complex(-beta, omega)])
    effect = np.zeros(piece.dimension)
    for i in range(piece.dimension):
        step = np.zeros(piece.dimension)
        step[i] = 0.5 * width[i]
        Q, KR = members.coefficients(np.vstack([centre + step, centre - step]))
        v = members.values(Q, KR, s)[:, 0]
        effect[i] = abs(v[0] - v[1])
    if not np.all(np.isfinite(effect)) or not effect.max() > 0:
        return int(np.argmax(rel))
    return int(np.argmax(effect))


def subdivide(box: ParameterBox, law: OutputFeedback, beta: float = 0.0, *,
              max_boxes: int = MAX_BOXES, time_limit: float = TIME_LIMIT,
              progress: bool = False) -> SubdivisionResult:
    """Decide ``Re lambda < -beta`` for every member of ``box`` by branch and bound.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    beta : float
        Shift of the line, 1/s.
    max_boxes : int
        Pieces to test at most.
    time_limit : float
        Seconds at most (checked between pieces).
    progress : bool
        Show a progress bar (pieces tested) on stderr.

    Returns
    -------
    SubdivisionResult
    """
    max_boxes, time_limit = check_budget(max_boxes, time_limit)
    start = time.perf_counter()
    total_volume = float(np.prod(np.where(box.upper > box.lower, box.upper - box.lower, 1.0)))
    heap: list[tuple[float, int, np.ndarray, np.ndarray]] = [(-1.0, 0, box.lower.copy(),
                                                              box.upper.copy())]
    counter, tested, proved, intervals, share = 1, 0, 0, 0, 0.0
    bar = progress_bar(max_boxes, "subdividing the box", enabled=progress)
    try:
        while heap:
            if tested >= max_boxes or time.perf_counter() - start > time_limit:
                why = (f"the budget of {max_boxes} pieces ran out" if tested >= max_boxes
                       else f"the time limit of {time_limit:g} s ran out")
                return SubdivisionResult("budget", tested, proved, share, intervals,
                                         time.perf_counter() - start, None,
                                         f"{why} with {100 * share:.3g} % of the box proved "
                                         f"({len(heap)} pieces left)")
            neg_vol, _, lo, hi = heapq.heappop(heap)
            piece = sub_box(box, lo, hi)
            fam = characteristic_family(piece, law, "center")
            res = prove(fam, 1.0, beta, FIRST_TRY_INTERVALS)
            tested += 1
            intervals += res["intervals"]
            bar.update(1)
            if res["ok"]:
                proved += 1
                share += -neg_vol
                continue
            if res.get("reference_unstable"):
                found = search_members(piece, law, fam, beta=beta, samples=0, starts=1,
                                       evaluations=30)
                if found.right_of(beta):
                    wit = found.witness(found_by="subdivision: the centre of a piece")
                    return SubdivisionResult("witness", tested, proved, share, intervals,
                                             time.perf_counter() - start, wit,
                                             "a piece holds a member with a proved zero right of "
                                             "the line")
            axis = _split_axis(box, law, piece, res.get("failed_at"), beta)
            mid = 0.5 * (lo[axis] + hi[axis])
            if not lo[axis] < mid < hi[axis]:
                return SubdivisionResult("budget", tested, proved, share, intervals,
                                         time.perf_counter() - start, None,
                                         "a piece cannot be split further (floating point)")
            for a, b in ((lo[axis], mid), (mid, hi[axis])):
                nlo, nhi = lo.copy(), hi.copy()
                nlo[axis], nhi[axis] = a, b
                vol = float(np.prod(np.where(nhi > nlo, nhi - nlo, 1.0))) / total_volume
                heapq.heappush(heap, (-vol, counter, nlo, nhi))
                counter += 1
    finally:
        bar.close()
    return SubdivisionResult("proved", tested, proved, 1.0, intervals,
                             time.perf_counter() - start, None, "")
