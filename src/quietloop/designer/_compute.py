"""What the page shows, from the package's own functions: float panels, the proof, the tune.

Nothing here is a computation of its own; each number comes from the library:

* :func:`float_panels` — the live panels (float estimates, recomputed on every change):
  the certificate's float sweep (:func:`~quietloop.analysis.robust_stability_margin` with
  ``rigorous=False``), its ``m*(omega)`` curve and the value set at the critical frequency
  (:func:`~quietloop.analysis.value_set`), the band gains ``|w -> e_i(j omega)|`` and
  ``|w -> u(j omega)|`` at the nominal plant (:func:`~quietloop.frequency_response`) and
  worst over the box (:func:`~quietloop.analysis.worst_case_curve`), and the time response
  of ``z`` and ``u`` (:func:`~quietloop.simulate`) at the nominal plant and at the box corner
  the certificate's witness points to;
* :func:`proof_job` — the rigorous certificate: the report behind ``quietloop certify``
  (:func:`~quietloop.analysis._certificate._certify_report.certify_designs`, with the command's defaults),
  read as structured data, so that its verdict, words, bracket, witness and JSON are the
  command's; then, when asked and the box is proved stable, ``certify --band``'s proved worst
  band gain of each output;
* :func:`sampled_job` — the deployed controller's sampled loop at the export card's ``Ts``:
  :func:`~quietloop.deploy.certify_sampled` itself (``margin=False``), in the page's words
  (:func:`sampled_head`);
* :func:`tune_job` — :func:`~quietloop.tuning.tune` on the page's ``[design]`` table.

The jobs take plain data (the scenario dictionary) and report through ``emit`` so that
they can run in a worker process (:mod:`quietloop.designer._jobs`).
"""

from __future__ import annotations

import math
import re
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import QuietloopError
from .._model import closed_loop, closed_loop_state
from .._scenario import Scenario, scenario_from_dict, scenario_to_dict
from ..analysis import (
    CertificateResult,
    certify_designs,
    frequency_response,
    robust_stability_margin,
    value_set,
    witness_text,
    worst_case_curve,
)
from ..deploy import SampledCertificate, certify_sampled
from ..simulation import simulate

__all__ = ["FloatPanels", "c_export_zip", "float_panels", "proof_job", "sampled_head", "sampled_job",
           "save_every", "tune_job", "verdict_head"]

#: points of the m*(omega) curve, of the band-gain curves and (at most) of each time trace
CURVE_POINTS = 400
GAIN_POINTS = 220
BAND_POINTS = 41
TRACE_POINTS = 1000
#: the value set at m = the margin's lower bound is drawn up to this scale (as certificate.png)
VALUE_SET_CAP = 50.0


def verdict_head(cert: CertificateResult, witness: str = "") -> str:
    """The verdict in the page's words: ``robustly stable (proof)``, ``unstable (witness ...)``,
    ``inconclusive (reason)``; a float estimate (``rigorous=False``) says that it is one.

    Parameters
    ----------
    cert : CertificateResult
    witness : str, optional
        The witness in words, as ``quietloop certify`` prints it after ``witness:``
        (:func:`~quietloop.analysis._certificate._certify_report.witness_text`).

    Returns
    -------
    str
    """
    if not cert.rigorous:  # the float sweep never proves; it reads m* against 1
        lo, hi = cert.margin
        word = ("unstable" if cert.verdict == "unstable" else "robustly stable" if lo >= 1.0
                else "inconclusive")
        return f"{word} by the float estimate m* ≈ {hi:.6g} (not a proof)"
    if cert.verdict == "robustly stable":
        return "robustly stable (proof)"
    if cert.verdict == "unstable":
        return f"unstable (witness {witness})" if witness else "unstable (witness)"
    return f"inconclusive ({cert.reason})"


def sampled_head(cert: SampledCertificate) -> str:
    """The sampled loop's verdict in the page's words.

    ``sampled at Ts = 0.005 s (double): robustly stable — every eigenvalue inside |z| <= 0.99945
    (decay >= 0.109 1/s)``; ``... unstable — witness q3 = -1, ...: 2 eigenvalue(s) outside the
    unit disk (proved), spectral radius 1.00025``; ``... inconclusive — (its reason)``.

    Parameters
    ----------
    cert : SampledCertificate

    Returns
    -------
    str
    """
    head = f"sampled at Ts = {cert.ts:.6g} s ({cert.precision}): {cert.verdict}"
    if cert.verdict == "robustly stable" and cert.rho_bound < 1:
        return (f"{head} — every eigenvalue inside |z| <= {cert.rho_bound:.5g} "
                f"(decay >= {cert.decay_rate:.3g} 1/s)")
    if cert.verdict == "robustly stable":
        return f"{head} — every eigenvalue strictly inside |z| < 1"
    if cert.witness is not None:
        w = cert.witness
        at = ", ".join(f"{k} = {v:.6g}" for k, v in w.params.items())
        return (f"{head} — witness {at}: {w.outside} eigenvalue(s) outside the unit disk "
                f"(proved), spectral radius {w.spectral_radius:.6g}")
    return f"{head} — {cert.reason}" if cert.reason else head


@dataclass
class FloatPanels:
    """The live panels of one design, all float estimates (see the module docstring).

    Attributes
    ----------
    estimate : CertificateResult or None
        The certificate's float sweep (``rigorous=False``); None without a box or when the
        certificate does not apply (:attr:`errors` says why).
    margin_omega, margin : ndarray
        ``m*(omega)`` (capped at 1e3) on frequencies up to the certificate's cutoff.
    value_box, value_lower : ndarray of complex
        The value set at the critical frequency at scale 1 and at the margin's lower bound
        (capped at :data:`VALUE_SET_CAP`), divided by ``|chi_nom|`` there.
    chi_nominal : complex
        The nominal member's ``chi`` there, on the same scale.
    gain_omega : ndarray
        Frequencies of the band-gain curves, rad/s.
    gain_nominal, gain_worst : dict of str to ndarray
        ``|w -> o(j omega)|`` per output ``e0..e{g-1}``, ``u``, at the nominal plant and worst
        over the box (missing when the box does not allow the exact worst case).
    band_peak : dict of str to (float, float)
        The largest nominal and worst values of those curves' points inside the band.
    time : ndarray
        Times of the traces, s.
    traces : dict of str to dict of str to ndarray
        ``{"nominal": {"z": ..., "u": ...}, "vertex": {...}}``; each trace has its own time
        axis under ``"t"``.
    vertex : dict of str to float or None
        The box corner the estimate's witness points to (where the box, scaled up, first
        loses stability), None without a witness.
    sim_messages : dict of str to str
        How each simulation ended.
    dt : float
        The nominal simulation's step, s (for :func:`save_every` of the next call).
    errors : list of str
        What could not be computed, and why (each panel without its data says so).
    seconds : dict of str to float
        Wall time of each part.
    """

    estimate: CertificateResult | None = None
    margin_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    value_box: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    value_lower: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    chi_nominal: complex = complex("nan")
    gain_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gain_nominal: dict[str, np.ndarray] = field(default_factory=dict)
    gain_worst: dict[str, np.ndarray] = field(default_factory=dict)
    band: tuple[float, float] = (400.0, 600.0)
    band_peak: dict[str, tuple[float, float]] = field(default_factory=dict)
    traces: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    vertex: dict[str, float] | None = None
    sim_messages: dict[str, str] = field(default_factory=dict)
    dt: float = math.nan
    errors: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def _margin_panels(out: FloatPanels, scn: Scenario) -> None:
    cert = robust_stability_margin(scn.box, scn.law, rigorous=False, decay_rate=False,
                                   witness_roots=False)
    out.estimate = cert
    fam = cert.family
    top = cert.omega_cutoff if math.isfinite(cert.omega_cutoff) and cert.omega_cutoff > 0 else 1e4
    omega = np.geomspace(top * 1e-4, top, CURVE_POINTS)
    wc = cert.critical_omega
    if math.isfinite(wc) and wc > 0:
        omega = np.union1d(omega, [wc])
    out.margin_omega, out.margin = omega, cert.margin_curve(omega, m_max=1e3)  # certificate.png's
    if math.isfinite(wc) and len(fam.generators):
        ref = abs(fam.evaluate(np.array([complex(-cert.beta, wc)]))["c"][0]) or 1.0
        out.value_box = value_set(fam, wc, 1.0, cert.beta) / ref
        lower = min(cert.margin[0], VALUE_SET_CAP)
        if lower > 0:
            out.value_lower = value_set(fam, wc, lower, cert.beta) / ref
        out.chi_nominal = complex(fam.evaluate(np.array([complex(-cert.beta, wc)]))["c"][0]) / ref
    if cert.witness is not None:
        box = scn.box
        out.vertex = {name: float(hi if cert.witness.params[name] > ref else lo)
                      for name, lo, hi, ref in zip(box.names, box.lower, box.upper,
                                                   box.reference(cert.scaling), strict=True)}


def _gain_panels(out: FloatPanels, scn: Scenario, band: tuple[float, float]) -> None:
    lo, hi = band
    omega = np.union1d(np.geomspace(lo / 20, hi * 20, GAIN_POINTS), np.linspace(lo, hi, BAND_POINTS))
    outputs = [f"e{i}" for i in range(scn.plant.gamma)] + ["u"]
    fr = frequency_response(scn.loop(), omega, "w", outputs)
    out.gain_omega = omega
    inside = (omega >= lo) & (omega <= hi)
    for k, o in enumerate(outputs):
        out.gain_nominal[o] = np.abs(fr.response[:, k, 0])
    if scn.box is not None:
        try:
            for o in outputs:
                out.gain_worst[o] = worst_case_curve(scn.box, scn.law, o, "w", omega)
        except QuietloopError as exc:
            out.gain_worst.clear()
            out.errors.append(f"worst gain over the box: {exc}")
    for o in outputs:
        worst = out.gain_worst.get(o)
        out.band_peak[o] = (float(np.max(out.gain_nominal[o][inside])),
                            math.nan if worst is None else float(np.max(worst[inside])))


def save_every(t_final: float, dt: float) -> int:
    """How many steps apart to save a run's points so that about :data:`TRACE_POINTS` remain.

    Parameters
    ----------
    t_final : float
        Horizon, s.
    dt : float
        The step of an earlier run of the same design (NaN: unknown, save every step).

    Returns
    -------
    int
    """
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(t_final)):
        return 1
    return max(1, int(t_final / dt / TRACE_POINTS))


def _trace(res: Any) -> dict[str, np.ndarray]:
    step = max(1, math.ceil(len(res.time) / TRACE_POINTS))
    return {"t": res.time[::step], "z": res["z0"][::step], "u": res["u"][::step]}


def _time_panels(out: FloatPanels, scn: Scenario, every: int) -> None:
    res = scn.simulate(save_every=every)
    out.traces["nominal"] = _trace(res)
    out.sim_messages["nominal"] = res.message
    out.dt = float(res.dt)
    if out.vertex is None:
        return
    plant = scn.box.plant_at(out.vertex)
    loop = closed_loop(plant, scn.law)
    x0 = closed_loop_state(loop, plant, list(scn.z0_values(out.vertex)))
    res = simulate(loop, scn.t_final, inputs={"w": scn.w, "f": scn.f}, x0=x0, dt=scn.dt,
                   rtol=scn.rtol, save_every=every)
    out.traces["vertex"] = _trace(res)
    out.sim_messages["vertex"] = res.message


def float_panels(scn: Scenario, band: tuple[float, float], *, every: int = 1) -> FloatPanels:
    """The live panels of a design (float estimates; see the module docstring).

    Each part that fails (e.g. a controller outside the certificate's conditions, a box the
    exact worst case does not support) leaves its data empty and says why in ``errors``;
    the other parts are still computed.

    Parameters
    ----------
    scn : Scenario
        The design, with its box.
    band : (float, float)
        The noise band, rad/s.
    every : int, optional
        Save every ``every``-th step of the simulations (what the plot shows anyway: see
        :func:`save_every`; the page passes it from the previous run's step).

    Returns
    -------
    FloatPanels
    """
    out = FloatPanels(band=band)
    parts: list[tuple[str, Callable[[], None]]] = [
        ("certificate", lambda: _margin_panels(out, scn)),
        ("band gains", lambda: _gain_panels(out, scn, band)),
        ("time response", lambda: _time_panels(out, scn, every)),
    ]
    if scn.box is None:
        out.errors.append("certificate: the scenario has no [box]: there is nothing to certify. "
                          "Fix: add a [box] (or [parameters] with ranges) in the plant text")
        parts = parts[1:]
    for name, part in parts:
        t0 = time.perf_counter()
        try:
            part()
        except QuietloopError as exc:
            out.errors.append(f"{name}: {exc}")
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            out.errors.append(f"{name}: {type(exc).__name__}: {exc}")
        out.seconds[name] = time.perf_counter() - t0
    return out


# ------------------------------------------------------------------- worker jobs
def _scenario_with_box(data: Mapping[str, Any], source: str) -> Any:
    """The scenario of ``data`` (its ``design`` table left out), refused without a box."""
    scn = scenario_from_dict({k: v for k, v in data.items() if k != "design"}, source=source)
    if scn.box is None:
        raise QuietloopError(f"{source}: box: is missing. Fix: give the scenario a box (the "
                             "uncertainty set) in the plant text")
    return scn


def proof_job(data: Mapping[str, Any], source: str, band: tuple[float, float],
              certify: bool = True, gains: bool = False, *,
              emit: Callable[[str, Any], None]) -> None:
    """``quietloop certify`` on the design
    (:func:`~quietloop.analysis._certificate._certify_report.certify_designs`),
    then ``certify --band``.

    Parameters
    ----------
    data : mapping
        The scenario dictionary.
    source : str
        For the messages.
    band : (float, float)
        The noise band of the gains, rad/s.
    certify : bool, optional
        False: only the gains (of a design already proved robustly stable).
    gains : bool, optional
        Also prove the band gains (``certify --band``: about a second per output for the
        paper's design), when the box is proved stable (a gain over a box with unstable
        members bounds nothing).
    emit : callable
        ``emit(kind, payload)``: ``"proof"`` with ``{"verdict", "head", "message", "report",
        "margin", "json", "seconds"}`` (``report``: the design's lines of ``quietloop
        certify``'s printout, ``CertifyReport.design_lines``; ``json``: what ``certify --json``
        writes), then ``"gains"`` with ``{"gains", "json"}``.
    """
    scn = _scenario_with_box(data, source)
    robust = not certify
    if certify:
        t0 = time.perf_counter()
        rep = certify_designs({scn.name: scn})  # the defaults of `quietloop certify`
        cert = rep.certificates[scn.name]
        emit("proof", {"verdict": cert.verdict, "head": verdict_head(cert, witness_text(cert)),
                       "message": cert.message, "report": rep.design_lines(scn.name),
                       "margin": list(cert.margin), "json": rep.to_dict(),
                       "seconds": time.perf_counter() - t0})
        robust = cert.robust
    if gains and robust:
        rep = certify_designs({scn.name: scn}, band=band)  # `quietloop certify --band LO HI`
        emit("gains", {"gains": rep.gains[scn.name], "json": rep.to_dict()})


def sampled_job(data: Mapping[str, Any], source: str, ts: float, precision: str = "double", *,
                emit: Callable[[str, Any], None]) -> None:
    """:func:`~quietloop.deploy.certify_sampled` of the design at ``ts`` (``margin=False``).

    Parameters
    ----------
    data : mapping
        The scenario dictionary.
    source : str
        For the messages.
    ts : float
        Sample time, s (dividing h).
    precision : {"double", "float"}, optional
        The C file's arithmetic.
    emit : callable
        ``emit("sampled", certificate)`` with the :class:`~quietloop.deploy.SampledCertificate`.
    """
    scn = _scenario_with_box(data, source)
    emit("sampled", certify_sampled(scn.box, scn.law, ts, precision, margin=False))


class _ProgressStream:
    """A stand-in for stderr that turns the tuner's progress bar into ``emit("progress", ...)``."""

    _COUNT = re.compile(r"(\d+)/(\d+)")

    def __init__(self, emit: Callable[[str, Any], None]) -> None:
        self.emit = emit
        self.last: tuple[int, int] | None = None

    def write(self, text: str) -> int:
        found = self._COUNT.findall(text)
        if found:
            n, total = (int(v) for v in found[-1])
            if (n, total) != self.last:
                self.last = (n, total)
                self.emit("progress", {"done": n, "total": total})
        return len(text)

    def flush(self) -> None:
        """Nothing to flush."""

    def isatty(self) -> bool:
        """Not a terminal."""
        return False


def tune_job(data: Mapping[str, Any], source: str, *, emit: Callable[[str, Any], None]) -> None:
    """:func:`~quietloop.tuning.tune` on the scenario and its ``[design]`` table, in this process.

    Parameters
    ----------
    data : mapping
        The scenario dictionary with its ``design`` table.
    source : str
        For the messages.
    emit : callable
        ``emit("progress", {"done", "total"})`` per finished local run, then
        ``emit("tuned", {"status", "controller", "summary", "seconds"})``.
    """
    from ..tuning import design_spec_from_dict, tune

    scn = scenario_from_dict({k: v for k, v in data.items() if k != "design"}, source=source)
    spec = design_spec_from_dict(data.get("design"), scn, source=source)
    total = len(spec.r_range or (None,)) * spec.starts + spec.polish
    emit("progress", {"done": 0, "total": total})
    stream = _ProgressStream(emit)
    stream.last = (0, total)
    saved, sys.stderr = sys.stderr, stream
    try:
        res = tune(scn, spec, workers=1, progress=True)
    finally:
        sys.stderr = saved
    emit("tuned", {"status": res.status, "controller": scenario_to_dict(res.tuned)["controller"],
                   "summary": res.format(), "seconds": res.seconds})


def c_export_zip(scn: Scenario, ts: float, name: str = "quietloop_ctrl") -> tuple[bytes, list[str], float]:
    """The ``quietloop export-c`` files of the design (:func:`~quietloop.deploy.export_c`), zipped.

    Parameters
    ----------
    scn : Scenario
    ts : float
        Sample time, s (must divide the delayed differences' h).
    name : str, optional
        Prefix of the C identifiers and of the file names.

    Returns
    -------
    (bytes, list of str, float)
        The zip, the names of the files in it, and the sample time used.

    Raises
    ------
    QuietloopError
        For a sample time that does not fit the law, or a bad name.
    """
    import io
    import tempfile
    import zipfile
    from pathlib import Path

    from ..deploy import controller_from_scenario, export_c

    ctrl = controller_from_scenario(scn, ts, check_loop=False)
    with tempfile.TemporaryDirectory() as tmp:
        out = export_c(ctrl, Path(tmp) / "c", name=name,
                       note=f"From the designer, scenario {scn.name!r}.")
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for path in (out.header, out.source):
                z.write(path, arcname=Path(path).name)
    return buf.getvalue(), [Path(out.header).name, Path(out.source).name], float(ctrl.ts)
