"""``quietloop export-c FILE --ts TS -o DIR``: the sampled controller of a scenario as C99.

Register it on the main parser with :func:`add_parser`; the handler :func:`cmd_export_c`
returns the exit status and raises :class:`~quietloop._errors.QuietloopError` on bad input
(the main CLI prints those and exits with 2).

Before writing, the handler checks the scenario's noise ``w`` and disturbance ``f`` for tones
at or above the Nyquist frequency ``pi/Ts`` (:func:`aliased_tones`): sampled without an
anti-aliasing filter they fold down into the loop's band (at ``Ts = 0.05`` s, noise at 500 and
2000 rad/s folds to 2.65 and 10.6 rad/s).  It certifies the sampled loop over the box and
refuses, without ``--force``, to write a controller whose sampled loop is proved unstable; the
proof's sentence (:func:`sampled_statement`) goes into the C header.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NamedTuple

from .._errors import ParameterError, invalid
from ._output import EXIT_NEGATIVE, OutputSteps

__all__ = ["AliasedTone", "add_parser", "aliased_tones", "cmd_export_c", "sampled_statement"]


class AliasedTone(NamedTuple):
    """A tone of a scenario signal that the sampler folds down (:func:`aliased_tones`)."""

    signal: str
    """``"w"`` (measurement noise) or ``"f"`` (disturbance)."""
    omega: float
    """Its frequency, rad/s."""
    alias: float
    """The frequency it appears at after sampling, in ``[0, pi/Ts]`` rad/s."""


def _tones(signal: Any) -> list[float]:
    """Frequencies (rad/s) of the nonzero sinusoids of a signal; [] for signals without tones."""
    from .._model import BandLimitedNoise, Sinusoids, SumSignal

    if isinstance(signal, SumSignal):
        return [w for part in signal.parts for w in _tones(part)]
    if isinstance(signal, BandLimitedNoise):
        signal = signal.as_sinusoids()
    if isinstance(signal, Sinusoids):
        return [float(w) for a, w in zip(signal.amplitudes, signal.frequencies, strict=True) if a]
    return []


def aliased_tones(scenario: Any, ts: float) -> list[AliasedTone]:
    """The tones of the scenario's noise ``w`` and disturbance ``f`` at or above ``pi/ts``.

    A sampler at ``ts`` cannot tell a tone at ``omega >= pi/ts`` from one at
    ``|omega - 2 pi k / ts|``: without an anti-aliasing filter before it, such a tone
    reaches the sampled loop at that low frequency.  Sinusoids, sums of signals and
    band-limited noise (its drawn sinusoids) are looked at; other signals have no tones.

    Parameters
    ----------
    scenario : Scenario
        Supplies ``scenario.w`` and ``scenario.f``.
    ts : float
        Sample time, s (> 0).

    Returns
    -------
    list of AliasedTone
        ``(signal, omega, alias)`` per offending tone, in the signals' order.

    Raises
    ------
    ParameterError
        For a sample time that is not a finite positive number.
    """
    try:
        step = float(ts)
    except (TypeError, ValueError):
        step = math.nan
    if not (math.isfinite(step) and step > 0):
        raise ParameterError(invalid("ts", ts, "is not a finite positive sample time",
                                     "give the sample time in seconds, > 0"))
    nyquist = math.pi / step
    out = []
    for name in ("w", "f"):
        for omega in _tones(getattr(scenario, name)):
            if omega >= nyquist:
                folded = abs(math.remainder(omega, 2 * nyquist))
                out.append(AliasedTone(name, omega, folded))
    return out


def _aliasing_warnings(tones: Sequence[AliasedTone], ts: float) -> list[str]:
    """One warning per signal with aliased tones: the tones, pi/Ts and the fix."""
    nyquist = math.pi / ts
    lines = []
    for name, what in (("w", "noise w"), ("f", "disturbance f")):
        mine = [t for t in tones if t.signal == name]
        if not mine:
            continue
        listed = mine if len(mine) <= 6 else [*mine[:3], *mine[-2:]]
        text = ", ".join(f"{t.omega:.6g} rad/s (appears at {t.alias:.4g} rad/s)" for t in listed)
        if len(mine) > len(listed):
            text = f"{len(mine)} tones, e.g. " + text
        lines.append(f"the scenario's {what} has tones at or above the Nyquist frequency "
                     f"pi/Ts = {nyquist:.6g} rad/s (Ts = {ts:g} s): {text}; sampled as they are, "
                     "they fold down into the loop. Fix: a smaller Ts (below pi/omega = "
                     f"{math.pi / max(t.omega for t in mine):.3g} s for the highest tone) or an "
                     "anti-aliasing (low-pass) filter before the sampler")
    return lines


def _sampled_certificate(scn: Any, ts: float, precision: str) -> Any:
    """The sampled loop's certificate over the scenario's box (or at its plant, without one)."""
    from .._model import ParameterBox
    from ..deploy import certify_sampled

    box = scn.box if scn.box is not None else ParameterBox(scn.plant, {})
    return certify_sampled(box, scn.law, ts, precision, margin=False)


def sampled_statement(cert: Any, over_box: bool) -> str:
    """One sentence on what the sampled certificate proved, for the printout and the C header.

    Parameters
    ----------
    cert : SampledCertificate
    over_box : bool
        Whether it is over a box (else at the scenario's one plant).

    Returns
    -------
    str
    """
    where = "every plant of the box" if over_box else "the scenario's plant (it has no box)"
    head = (f"Sampled loop (plant under a zero-order hold at Ts = {cert.ts:g} s, this "
            f"controller's {cert.precision} coefficients), over {where}:")
    if cert.verdict == "robustly stable" and cert.rho_bound < 1:
        return (f"{head} robustly stable, proved: every eigenvalue inside |z| <= "
                f"{cert.rho_bound:.8g} (decay >= {cert.decay_rate:.4g} 1/s).")
    if cert.verdict == "robustly stable":
        return f"{head} robustly stable, proved: every eigenvalue strictly inside |z| < 1."
    if cert.verdict == "unstable":
        w = cert.witness
        return (f"{head} UNSTABLE, proved: at {w.params} {w.outside} eigenvalue(s) lie "
                f"outside the unit disk (spectral radius {w.spectral_radius:.6g}).")
    return f"{head} not decided ({cert.reason}); not proved stable."


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``export-c`` sub-command to an ``add_subparsers()`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its handler is :func:`cmd_export_c`, set as ``func``).
    """
    p = subparsers.add_parser(
        "export-c", help="write the sampled controller of a TOML scenario as C99 code",
        description="Discretize the scenario's controller exactly at sample time TS (ZOH on the "
                    "sampled y, u_k applied on [t_k, t_k + TS)) and write NAME.h and NAME.c "
                    "(no heap, fixed-size arrays) into DIR.  Warns when the scenario's noise or "
                    "disturbance has tones at or above the Nyquist frequency pi/TS.")
    p.add_argument("file", help="scenario file (.toml)")
    p.add_argument("--ts", type=float, required=True, help="sample time [s]; must divide h")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--float", dest="use_float", action="store_true",
                   help="single precision state and arithmetic (default double); the same as "
                        "--precision float")
    p.add_argument("--precision", choices=("double", "float"), default=None,
                   help="the C arithmetic (default double)")
    p.add_argument("--name", default="quietloop_ctrl",
                   help="prefix of the C identifiers (default quietloop_ctrl)")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that holds other files, and write a controller "
                        "whose sampled loop is proved unstable over the box")
    p.add_argument("--y-range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="sensor range; samples outside it are bad")
    p.add_argument("--on-bad", choices=("estimate", "hold"), default="estimate",
                   help="filter input in place of a bad sample: the controller's own estimate of "
                        "y (default) or the last valid sample")
    p.add_argument("--out-of-range", choices=("bad", "clip"), default="bad",
                   help="treat samples outside --y-range as bad (default) or clip them")
    p.add_argument("--u-range", nargs=2, type=float, metavar=("LO", "HI"), help="output clamp")
    p.add_argument("--max-bad", type=int, default=None, metavar="N",
                   help="flag a sensor fault after N bad samples in a row")
    p.add_argument("--no-loop-check", action="store_true",
                   help="skip the float eigenvalue check of the sampled loop at the nominal plant "
                        "(the certificate over the box is always made)")
    p.set_defaults(func=cmd_export_c)
    return p


def cmd_export_c(args: argparse.Namespace) -> int:
    """Run ``export-c``; returns 0 (files written; stability and aliasing warnings go to stderr).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_parser`.

    Returns
    -------
    int
        0, :data:`EXIT_NEGATIVE` when the sampled loop is proved unstable over the box and
        nothing was written (without ``--force``), or :data:`EXIT_PARTIAL` when the files are
        written but the summary failed.

    Raises
    ------
    QuietloopError
        For a bad scenario, sample time, name, policy or output folder.
    """
    from .._scenario import load_scenario
    from ..deploy import (
        HOLD_CONVENTION,
        DiscretizationWarning,
        SamplePolicy,
        controller_from_scenario,
        export_c,
    )

    steps = OutputSteps("export-c")
    scn = load_scenario(args.file)
    y_lo, y_hi = args.y_range or (None, None)
    u_lo, u_hi = args.u_range or (None, None)
    policy = SamplePolicy(y_min=y_lo, y_max=y_hi, on_bad=args.on_bad,
                          out_of_range=args.out_of_range, u_min=u_lo, u_max=u_hi,
                          max_consecutive_bad=args.max_bad)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DiscretizationWarning)
        ctrl = controller_from_scenario(scn, args.ts, policy, check_loop=not args.no_loop_check)
    notes = [str(w.message) for w in caught] + _aliasing_warnings(aliased_tones(scn, ctrl.ts),
                                                                  ctrl.ts)
    for note in notes:
        print(f"quietloop export-c: warning: {note}", file=sys.stderr)
    precision = args.precision or ("float" if args.use_float else "double")
    cert = _sampled_certificate(scn, ctrl.ts, precision)
    proof = sampled_statement(cert, scn.box is not None)
    if cert.verdict == "unstable" and not args.force:
        print(f"quietloop export-c: error: {proof} Nothing was written. Fix: a smaller --ts "
              "(quietloop certify FILE --ts-scan finds the largest proved), or --force to write "
              "it anyway", file=sys.stderr)
        return EXIT_NEGATIVE
    out = export_c(ctrl, args.output, name=args.name, precision=precision, force=args.force,
                   note=f"From scenario {scn.name!r} ({args.file}).\n{proof}")

    def summary() -> None:
        c = ctrl.coefficients
        print(f"{scn.name}: controller sampled at Ts = {ctrl.ts:g} s ({out.precision})")
        print(f"  {HOLD_CONVENTION}")
        print(f"  {c.n_states} filter/observer state(s), ring buffer {c.buffer_len} x "
              f"{c.n_signals}, {c.lags.size} delayed tap(s)")
        print(f"  {proof}")
        print(f"  wrote {out.header} and {out.source}")
        for note in notes:
            print(f"  warning: {note}")

    steps.attempt("summary printout", summary)
    return steps.status()
