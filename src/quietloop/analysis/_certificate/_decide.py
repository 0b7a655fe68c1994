"""From a sufficient test to a decision: the search for a member and the subdivision.

The value-set certificate of a family whose parameters enter nonlinearly (products, powers,
a rational model multiplied through by its denominator) is sufficient only: it can fail on a
stable box, and it finds no witness on an unstable one.  :func:`decide` completes it:

1. the float search of :mod:`~quietloop.analysis._certificate._member_search` (vertices, Sobol points, a
   local search on the rightmost zero); a member whose zero is proved right of the line
   is the witness: "unstable", and ``m*``'s upper end is the smallest scale holding it;
2. otherwise the subdivision of :mod:`~quietloop.analysis._certificate._subdivision`, within its budget:
   every piece proved is "robustly stable", a piece holding a proved unstable member is
   "unstable", and a budget that runs out leaves "inconclusive" with the share proved.

The worst member found also bounds the decay rate from above (a proved zero at ``Re = x``:
``beta* <= -x``), and no estimate is left above a witness: a float end that crosses one is
replaced by the witness's bound, and the reason says so.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from ..._model import OutputFeedback, ParameterBox
from ._member_search import scale_of, search_members
from ._subdivision import MAX_BOXES, TIME_LIMIT, subdivide

__all__ = ["consistent_decay", "decide"]


def consistent_decay(dec: Any) -> Any:
    """The decay bracket with a float lower end that crosses its witness discarded.

    A proved lower end above a proved upper end would be a contradiction, and is left for the
    tests to catch; an estimate (``certified`` False) above the witness's bound is replaced by
    that bound, with the reason.
    """
    if dec is None or dec.lower <= dec.upper or dec.certified:
        return dec
    return dataclasses.replace(
        dec, lower=dec.upper,
        reason=(f"the float estimate {dec.lower:.6g} 1/s lay above the witness's bound "
                f"{dec.upper:.6g} 1/s and was discarded" + (f"; {dec.reason}" if dec.reason else "")))


def decide(cert: Any, box: ParameterBox, law: OutputFeedback, *,
           max_boxes: int = MAX_BOXES, time_limit: float = TIME_LIMIT, progress: bool = False,
           seed: int = 0, found: Any = None) -> Any:
    """The certificate of a nonlinear family, completed by the search and the subdivision.

    Parameters
    ----------
    cert : CertificateResult
        The value-set certificate (rigorous) of ``box`` and ``law`` (this module takes it as it
        comes, so that the certificate's module can call it without a cycle).
    box : ParameterBox
    law : OutputFeedback
    max_boxes : int
        Pieces the subdivision may test (0: none).
    time_limit : float
        Seconds the subdivision may take.
    progress : bool
        Progress bar of the subdivision on stderr.
    seed : int
        Seed of the search's Sobol points.
    found : MemberSearch, optional
        The search's result when the caller already ran it (same box and law).

    Returns
    -------
    CertificateResult
        With the verdict decided where the budget allowed, ``margin`` and ``decay_rate`` never
        above a witness, and :attr:`~CertificateResult.subdivision` filled when it ran.
    """
    start = time.perf_counter()
    fam = cert.family
    if fam is None or fam.affine or not cert.rigorous:
        return cert  # decided by the value sets alone (its decay bracket already consistent)
    beta = cert.beta
    dec = cert.decay_rate
    floor_beta = max(beta, dec.lower if dec is not None else beta)
    if found is None or (found.root is None and floor_beta > beta):
        found = search_members(box, law, fam, beta=floor_beta, seed=seed)
    lo, hi = cert.margin
    verdict, reason, witness, notes = cert.verdict, cert.reason, cert.witness, list(cert.notes)
    if found.proved and dec is not None:
        bound = -(found.root[0] - found.root_radius)
        if bound < dec.upper or (dec.witness is None and bound <= dec.upper):
            wit = found.witness()
            dec = dataclasses.replace(dec, upper=bound, witness=wit)
    dec = consistent_decay(dec)
    if verdict != "robustly stable" and found.right_of(beta):
        verdict, reason, witness = "unstable", "", found.witness()
        hi = min(hi, found.scale)
        lo = min(lo, hi)
        notes.append(f"witness found by a search over {found.points} members of the box")
    sub = None
    if verdict == "inconclusive" and max_boxes > 0:
        res = subdivide(box, law, beta, max_boxes=max_boxes, time_limit=time_limit,
                        progress=progress)
        sub = res.to_dict()
        if res.outcome == "proved":
            verdict, reason, lo = "robustly stable", "", max(lo, 1.0)
            notes.append(f"decided by subdividing the box into {res.proved_boxes} pieces, each "
                         "proved (m* >= 1; the upper end is not searched)")
        elif res.outcome == "witness":
            ref = np.array([fam.reference[nm] for nm in box.names], dtype=float)
            point = np.array([res.witness.params[nm] for nm in box.names], dtype=float)
            # the piece's search gave its scale about the piece: take it about the box's reference
            witness = dataclasses.replace(res.witness, scale=scale_of(box, ref, point))
            verdict, reason = "unstable", ""
            hi = min(hi, witness.scale)
            lo = min(lo, hi)
            notes.append(f"witness found by subdividing the box ({res.boxes} pieces)")
        else:
            reason = f"{reason}; subdivision: {res.reason}" if reason else f"subdivision: {res.reason}"
    elif verdict == "inconclusive":
        reason = f"{reason}; no subdivision (max_boxes = 0)" if reason else "no subdivision"
    if witness is not None and not math.isfinite(hi):
        hi = witness.scale
    return dataclasses.replace(cert, verdict=verdict, margin=(float(lo), float(hi)),
                               witness=witness, decay_rate=dec, reason=reason,
                               notes=tuple(notes), subdivision=sub,
                               seconds=cert.seconds + time.perf_counter() - start)
