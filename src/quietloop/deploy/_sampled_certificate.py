"""The certificate of the deployed controller: the sampled loop, over the whole box.

:func:`certify_sampled` proves or refutes that, for every member of the box, the loop of the
continuous plant under a zero-order hold at ``Ts`` with exactly the discrete controller that
``export-c`` writes (its coefficients as the C file's binary numbers, ``double`` or ``float``)
has every eigenvalue strictly inside the unit disk, and bounds the spectral radius over the box.
:func:`sampled_ts_scan` does so for each admissible ``Ts = h / N``.

The steps (:mod:`~quietloop.deploy._sampled_proof` has the proofs):

1. a float search: the spectral radius of the loop matrix at the nominal member, the vertices
   and 64 seeded Sobol points; the worst member is the candidate witness;
2. where the worst is at or outside the unit circle, the winding count of that member proves how
   many eigenvalues lie outside ("unstable", with the member as witness);
3. else the nominal member's winding count on ``|z| = rho`` and zero exclusion over the box on
   that circle, first for ``rho = rho_search ** decay_share`` (that share of the searched worst
   decay rate), then for ``rho = 1``: the first that holds is the proved bound
   ``rho* <= rho``, decay ``-ln(rho) / Ts``;
4. the margin ``m*``: the float scale at which the search's members first reach the unit circle,
   a proof just below it, and a witness just above it.

Hold and timing conventions are :data:`~quietloop.deploy.HOLD_CONVENTION`'s.  For an LTI plant
under a zero-order hold, the sampled loop's stability is the hybrid loop's: between samples the
plant's state is ``e^{A s} x_k`` plus the held input's response, bounded by a constant times
``|x_k| + |u_k|``, so the continuous signals decay at the sampled loop's rate.  The ``float``
controller's arithmetic rounding is not a stability question: it is a bounded additive noise
(about ``2^-24`` of each product) driving a loop proved stable, so it reaches the output at the
loop's noise gain; what the proof takes from ``float`` is its rounded coefficients.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._model import OutputFeedback, ParameterBox
from ..analysis import Verdict, member_cloud
from ._law import ControllerCoefficients, discretize_law
from ._sampled_loop import sampled_loop
from ._sampled_proof import exclude, winding_count
from ._sampled_terms import controller_terms, rounded

__all__ = ["SampledCertificate", "SampledWitness", "certify_sampled"]

#: the share of the searched worst decay rate proved first
DECAY_SHARE = 0.5
#: pieces of the box each proof may use, and its seconds (as the continuous certificate's)
MAX_PIECES = 400
TIME_LIMIT = 120.0


@dataclass(frozen=True)
class SampledWitness:
    """A member of the box whose sampled loop is proved unstable.

    Attributes
    ----------
    params : dict of str to float
        The member's parameter values, in the box's name order.
    outside : int
        The number of eigenvalues of its sampled loop outside the unit disk, proved (the winding
        count of its characteristic function on ``|z| = 1``).
    spectral_radius : float
        The spectral radius of its loop matrix (float eigenvalues).
    eigenvalue : complex
        Its eigenvalue of largest modulus (float).
    """

    params: dict[str, float]
    outside: int
    spectral_radius: float
    eigenvalue: complex

    def to_dict(self) -> dict[str, Any]:
        """The JSON record (``docs/schema/certify_sampled.schema.json``'s ``witness``).

        Returns
        -------
        dict
            ``params``, ``outside``, ``spectral_radius`` and ``eigenvalue`` (``[re, im]``).
        """
        return {"params": dict(self.params), "outside": self.outside,
                "spectral_radius": self.spectral_radius,
                "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag]}


@dataclass(frozen=True)
class SampledCertificate:
    """The verdict of the sampled loop over a box.

    Attributes
    ----------
    verdict : Verdict
        ``"robustly stable"`` (proved: every eigenvalue of every member's sampled loop inside
        ``|z| <= rho_bound < 1``), ``"unstable"`` (a witness member with a proved count of
        eigenvalues outside the unit disk) or ``"inconclusive"`` (the budget ran out).
    ts : float
        Sample time, s.
    precision : str
        ``"double"`` or ``"float"``: the coefficients proved.
    rho_bound : float or None
        Proved upper bound of the spectral radius over the box; 1.0 when only stability was
        proved (every eigenvalue strictly inside the unit circle, no smaller radius).
    decay_rate : float or None
        ``-ln(rho_bound) / ts`` (1/s): every member's sampled loop decays at least this fast.
    rho_search : float
        The largest float spectral radius among the members searched (a search, not a proof).
    worst : dict
        That member (parameter values).
    witness : SampledWitness or None
        For "unstable": the member, with the proved number of its eigenvalues outside the unit
        disk.
    margin : tuple of (float or None, float or None)
        ``(lower, upper)`` of m*: the box scaled by ``lower`` about the nominal is proved stable,
        the member at ``upper`` is proved unstable (None where not found).
    pieces, tests : int
        Pieces of the box and (piece, arc) tests of the proofs.
    share_proved : float
        Share of the box proved at the last failing radius ("inconclusive" only).
    reason : str
        Why inconclusive (empty otherwise).
    seconds : float
    sizes : dict
        ``n`` (plant), ``n_c`` (controller states), ``buffer`` (ring buffer length).
    """

    verdict: Verdict
    ts: float
    precision: str
    rho_bound: float | None
    decay_rate: float | None
    rho_search: float
    worst: dict
    witness: SampledWitness | None
    margin: tuple
    pieces: int
    tests: int
    share_proved: float
    reason: str
    seconds: float
    sizes: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))

    @property
    def proved(self) -> bool:
        """True for a proof ("robustly stable") or a proved witness ("unstable")."""
        return self.verdict in ("robustly stable", "unstable")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (strict: no NaN or infinity)."""
        return {"verdict": self.verdict.value, "ts": self.ts, "precision": self.precision,
                "rho_bound": self.rho_bound, "decay_rate": self.decay_rate,
                "rho_search": self.rho_search, "worst": self.worst,
                "witness": None if self.witness is None else self.witness.to_dict(),
                "margin": list(self.margin), "pieces": self.pieces, "tests": self.tests,
                "share_proved": self.share_proved, "reason": self.reason,
                "seconds": self.seconds, "sizes": self.sizes,
                "method": "zero exclusion of the sampled loop's characteristic function on "
                          "|z| = rho (delta form, ball arithmetic) over pieces of the box, and "
                          "the nominal member's winding count"}

    def format(self) -> str:
        """A few lines for a terminal."""
        head = f"sampled loop at Ts = {self.ts:.6g} s ({self.precision}): {self.verdict}"
        lines = [head]
        if self.verdict == "robustly stable" and self.rho_bound < 1:
            lines.append(f"  proved: every eigenvalue of every member inside |z| <= "
                         f"{self.rho_bound:.8g} (decay >= {self.decay_rate:.5g} 1/s)")
        elif self.verdict == "robustly stable":
            lines.append("  proved: every eigenvalue of every member strictly inside |z| < 1 (no "
                         "radius below 1 proved: try a smaller --decay-share)")
        if self.witness is not None:
            w = self.witness
            lines.append(f"  witness {w.params}: {w.outside} eigenvalue(s) outside the unit "
                         f"disk (proved), spectral radius {w.spectral_radius:.6g}")
        if self.reason:
            lines.append(f"  {self.reason}")
        lo, hi = self.margin
        if lo is not None or hi is not None:
            lines.append(f"  m* in [{_fmt(lo)}, {_fmt(hi)}] (lower end proved, upper a proved "
                         "witness)")
        lines.append(f"  search: largest spectral radius {self.rho_search:.8g} at {self.worst}")
        return "\n".join(lines)

    def plot(self, ax: Any = None) -> Any:
        """The worst searched member's eigenvalues, the unit circle and the proved radius.

        Parameters
        ----------
        ax : matplotlib Axes, optional

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 5))
        t = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(t), np.sin(t), "k-", lw=0.8, label="unit circle")
        if self.rho_bound is not None:
            ax.plot(self.rho_bound * np.cos(t), self.rho_bound * np.sin(t), "g--", lw=0.8,
                    label=f"proved bound {self.rho_bound:.6g}")
        eig = self.sizes.get("worst_eigenvalues")
        if eig:
            ev = np.array([complex(a, b) for a, b in eig])
            ax.plot(ev.real, ev.imag, "rx", ms=4, label="worst searched member")
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.set_title(f"sampled loop, Ts = {self.ts:.4g} s: {self.verdict}")
        ax.legend(loc="lower left", fontsize=8)
        return ax


def _fmt(v: float | None) -> str:
    return "?" if v is None else f"{v:.5g}"


def _radius(box: ParameterBox, law: OutputFeedback, coeffs: ControllerCoefficients,
            point: np.ndarray) -> tuple[float, complex, np.ndarray]:
    loop = sampled_loop(box.plant_at(point), law, coeffs.ts, coefficients=coeffs)
    eig = np.linalg.eigvals(loop.A)
    i = int(np.argmax(np.abs(eig)))
    return float(abs(eig[i])), complex(eig[i]), eig


def _scaled(box: ParameterBox, scale: float) -> tuple[np.ndarray, np.ndarray]:
    q0 = box.nominal_point
    return q0 + scale * (box.lower - q0), q0 + scale * (box.upper - q0)


def certify_sampled(box: ParameterBox, law: OutputFeedback, ts: float, precision: str = "double",
                    *, margin: bool = True, decay_share: float = DECAY_SHARE,
                    max_pieces: int = MAX_PIECES,
                    time_limit: float = TIME_LIMIT, progress: bool = False) -> SampledCertificate:
    """Prove or refute the robust stability of the deployed, sampled controller over a box.

    Parameters
    ----------
    box : ParameterBox
        The plant's box (coefficients or physical parameters that multiply or divide).
    law : OutputFeedback
        The design; it is sampled exactly as ``export-c`` samples it.
    ts : float
        Sample time, s (dividing ``h``).
    precision : {"double", "float"}, optional
        The C file's arithmetic; ``float`` proves the coefficients rounded to single precision.
    margin : bool, optional
        Also bracket the margin m* (a few more proofs).
    decay_share : float, optional
        The radius proved first is ``rho_search ** decay_share``: that share of the searched
        worst member's decay rate (then, failing it, plain stability, ``rho = 1``).  Closer to 1
        is tighter and dearer.
    max_pieces : int, optional
        Pieces of the box each proof may use.
    time_limit : float, optional
        Seconds for the whole certificate.
    progress : bool, optional
        A progress bar on stderr.

    Returns
    -------
    SampledCertificate

    Raises
    ------
    ParameterError
        For a bad ``ts`` (not dividing the delays), ``precision`` or budget, a plant whose
        coefficients are not rational in the parameters, or a ``ts`` long against the plant's
        fastest mode.
    """
    from .._lib import progress_bar

    _check_budget(precision, max_pieces, decay_share, time_limit)
    start = time.perf_counter()
    loop = _SampledLoop.build(box, law, ts, precision, start + float(time_limit))
    margin = margin and box.dimension > 0
    search = _search(loop)
    bar = progress_bar(max_pieces, f"sampled loop, Ts = {ts:g} s", progress)
    done = _Outcome(loop, search, bar, start)
    if search.rho >= 1.0:  # step 2: the worst member searched, proved unstable
        wit = loop.witness_at(search.cloud[search.worst_index])
        if wit is not None:
            mrg = _margin(loop, search.cloud, None) if margin else (None, None)
            return done(Verdict.UNSTABLE, witness=wit, margin=mrg)
    proofs = _prove_radius(loop, search, decay_share, max_pieces, bar)  # step 3
    if proofs.witness is not None:
        return done(Verdict.UNSTABLE, witness=proofs.witness, proofs=proofs)
    if proofs.rho is None:
        return done(Verdict.INCONCLUSIVE, proofs=proofs, share=proofs.share, reason=proofs.reason)
    mrg = _margin(loop, search.cloud, 1.0) if margin else (1.0, None)  # step 4
    return done(Verdict.ROBUSTLY_STABLE, rho=proofs.rho, margin=mrg, proofs=proofs, share=1.0)


def _check_budget(precision: str, max_pieces: Any, decay_share: Any, time_limit: Any) -> None:
    """Refuse a precision that is no C floating type and a budget that is no budget."""
    if precision not in ("double", "float"):
        raise ParameterError(invalid("precision", precision, "is not a C floating type",
                                     'use "double" or "float"'))
    if isinstance(max_pieces, bool) or int(max_pieces) != max_pieces or max_pieces < 1:
        raise ParameterError(invalid("max_pieces", max_pieces, "must be an integer >= 1",
                                     f"give e.g. {MAX_PIECES}"))
    if not (isinstance(decay_share, int | float) and 0 < decay_share < 1):
        raise ParameterError(invalid("decay_share", decay_share, "must lie in (0, 1)",
                                     f"give e.g. {DECAY_SHARE:g}"))
    if not (isinstance(time_limit, int | float) and time_limit > 0 and math.isfinite(time_limit)):
        raise ParameterError(invalid("time_limit", time_limit, "must be a finite number of "
                                     "seconds > 0", f"give e.g. {TIME_LIMIT:g}"))


@dataclass(frozen=True)
class _SampledLoop:
    """The loop being certified: the box, the controller as the C file rounds it, the deadline.

    ``need`` is the number of eigenvalues of a member's sampled loop (plant and controller
    states): all of them inside the circle is what a winding count must find.
    """

    box: ParameterBox
    law: OutputFeedback
    coeffs: ControllerCoefficients
    precision: str
    terms: Any
    need: int
    deadline: float
    sizes: dict[str, int]

    @classmethod
    def build(cls, box: ParameterBox, law: OutputFeedback, ts: float, precision: str,
              deadline: float) -> _SampledLoop:
        """The law sampled at ``ts`` as ``export-c`` samples it, in ``precision``."""
        coeffs = rounded(discretize_law(law, ts, warn=False), precision)
        terms = controller_terms(coeffs)
        n = box.plant.n
        sizes = {"n": n, "n_c": terms.n_states, "buffer": terms.buffer_len}
        return cls(box, law, coeffs, precision, terms, n + terms.n_states, deadline, sizes)

    def radius(self, point: np.ndarray) -> tuple[float, complex, np.ndarray]:
        """Spectral radius, the eigenvalue of largest modulus and all eigenvalues at ``point``."""
        return _radius(self.box, self.law, self.coeffs, point)

    def witness_at(self, point: np.ndarray) -> SampledWitness | None:
        """The member at ``point`` as a witness, when its winding count proves it unstable."""
        k, _ = winding_count(self.box, self.terms, point, 1.0, deadline=self.deadline)
        if k is None or k >= self.need:
            return None
        r, e, _ = self.radius(point)
        return SampledWitness(params=self.box.point_dict(point), outside=self.need - k,
                              spectral_radius=r, eigenvalue=e)


@dataclass(frozen=True)
class _Search:
    """Step 1: the float spectral radii of the member cloud, and its worst member."""

    cloud: np.ndarray
    worst_index: int
    rho: float
    worst: dict[str, float]
    worst_eigenvalues: list[list[float]]


def _search(loop: _SampledLoop) -> _Search:
    """The float spectral radii of the member cloud (nominal, vertices, Sobol points)."""
    box = loop.box
    cloud = member_cloud(box) if box.dimension else box.nominal_point[None]
    radii = [loop.radius(p) for p in cloud]
    iw = int(np.argmax([r[0] for r in radii]))
    rho_s, _, eig_w = radii[iw]
    return _Search(cloud, iw, rho_s, box.point_dict(cloud[iw]),
                   [[float(e.real), float(e.imag)] for e in eig_w])


@dataclass(frozen=True)
class _Proofs:
    """Step 3: the radius proved (None: none), or the nominal member as a witness, and the
    work and the share of the box proved at the last radius that failed."""

    rho: float | None = None
    witness: SampledWitness | None = None
    pieces: int = 0
    tests: int = 0
    share: float = 0.0
    reason: str = ""


def _prove_radius(loop: _SampledLoop, search: _Search, decay_share: float, max_pieces: int,
                  bar: Any) -> _Proofs:
    """The nominal member's winding count and zero exclusion over the box on ``|z| = rho``:
    first for a share of the searched worst decay rate, then for plain stability."""
    box = loop.box
    levels = [] if search.rho >= 1.0 else [search.rho ** float(decay_share), 1.0]
    share, reason, pieces, tests = 0.0, "", 0, 0
    for rho in levels or [1.0]:
        k, arcs = winding_count(box, loop.terms, box.nominal_point, rho, deadline=loop.deadline)
        if k is None:
            reason = f"the nominal member has an eigenvalue on or near |z| = {rho:.8g}"
            continue
        if k != loop.need:
            if rho >= 1.0:
                wit = loop.witness_at(box.nominal_point)
                if wit is not None:
                    return _Proofs(witness=wit, pieces=pieces, tests=tests)
            continue
        res = exclude(box, loop.terms, box.lower, box.upper, rho, arcs,
                      max_pieces=max_pieces, deadline=loop.deadline, tick=bar.update)
        pieces += res.pieces
        tests += res.arcs
        if res.proved:
            return _Proofs(rho=rho, pieces=pieces, tests=tests, share=share, reason=reason)
        share = res.share_proved
        reason = (f"the proof on |z| = {rho:.8g} ran out of {res.budget} with "
                  f"{100 * res.share_proved:.1f} % of the box proved")
        if res.budget == "time":
            break
    return _Proofs(pieces=pieces, tests=tests, share=share, reason=reason)


@dataclass(frozen=True)
class _Outcome:
    """Writes the certificate once a step has decided, the progress bar closed."""

    loop: _SampledLoop
    search: _Search
    bar: Any
    start: float

    def __call__(self, verdict: Verdict, *, rho: float | None = None,
                 witness: SampledWitness | None = None, margin: tuple = (None, None),
                 proofs: _Proofs | None = None, share: float = 0.0,
                 reason: str = "") -> SampledCertificate:
        self.bar.close()
        ts = self.loop.coeffs.ts
        decay = None if rho is None else (-math.log(rho) / ts if rho > 0 else None)
        work = proofs or _Proofs()
        return SampledCertificate(verdict, float(ts), self.loop.precision, rho, decay,
                                  float(self.search.rho), self.search.worst, witness, margin,
                                  work.pieces, work.tests, share, reason,
                                  time.perf_counter() - self.start,
                                  {**self.loop.sizes,
                                   "worst_eigenvalues": self.search.worst_eigenvalues})


def _crossing(loop: _SampledLoop, point: np.ndarray, s_max: float) -> float:
    """The float scale along the ray from the nominal through ``point`` where the spectral
    radius first reaches 1 (``inf`` when not below ``s_max``)."""
    q0 = loop.box.nominal_point

    def rad(s: float) -> float:
        return loop.radius(q0 + s * (point - q0))[0]

    if np.allclose(point, q0) or rad(s_max) < 1.0:
        return math.inf
    lo, hi = 0.0, s_max
    if rad(1.0) >= 1.0:
        hi = 1.0
    else:
        lo = 1.0
    while hi - lo > 1e-3 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rad(mid) < 1.0 else (lo, mid)
    return hi


def _margin(loop: _SampledLoop, cloud: np.ndarray,
            proved: float | None) -> tuple[float | None, float | None]:
    """``(lower, upper)`` of m*: a proof just below the searched crossing, a witness above it."""
    box, terms, need, deadline = loop.box, loop.terms, loop.need, loop.deadline
    s_max = min(8.0, 0.999 * box.scale_limit())
    cross = [_crossing(loop, p, s_max) for p in cloud]
    i = int(np.argmin(cross))
    s_f = cross[i]
    upper = None
    if math.isfinite(s_f):
        q0 = box.nominal_point
        for bump in (1e-3, 1e-2):
            s = s_f * (1 + bump)
            if loop.witness_at(q0 + s * (cloud[i] - q0)) is not None:
                upper = s
                break
    lower = proved
    target = s_f if math.isfinite(s_f) else s_max
    k, arcs = winding_count(box, terms, box.nominal_point, 1.0, deadline=deadline)
    if k == need:
        for shrink in (0.95, 0.8):
            s = target * shrink
            if (lower is not None and s <= lower) or time.perf_counter() > deadline:
                break
            lo, hi = _scaled(box, s)
            if exclude(box, terms, lo, hi, 1.0, arcs, max_pieces=MAX_PIECES,
                       deadline=deadline).proved:
                lower = s
                break
    return lower, upper
