"""``quietloop export-c FILE --ts TS -o DIR``: the sampled controller of a scenario as C99.

Register it on the main parser with :func:`add_export_c_parser`; the handler
:func:`export_c_command` returns the exit status and raises
:class:`~quietloop._errors.QuietloopError` on bad input (the main CLI prints
those and exits with 2).

Before writing, the handler checks the scenario's noise ``w`` and disturbance
``f`` for tones at or above the Nyquist frequency ``pi/Ts`` (:func:`aliased_tones`):
sampled without an anti-aliasing filter they fold down into the loop's band (at
``Ts = 0.05`` s, noise at 500 and 2000 rad/s folds to 2.65 and 10.6 rad/s).

This module also holds the rule every ``quietloop`` command follows,
:class:`OutputSteps`: the numbers are written first, and a printout or a figure
that fails is reported on stderr and turns the exit status into
:data:`EXIT_PARTIAL` (3) instead of losing what was computed (for ``certify``, only
when every verdict is robustly stable: 1 and :data:`EXIT_INCONCLUSIVE` (4) keep their
status).  It lives here, one
layer below :mod:`quietloop.app._cli`, so that the sub-commands of the design and
campaign packages can use it too (imports go one way).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

from .._errors import ParameterError, QuietloopError, invalid

__all__ = ["EXIT_INCONCLUSIVE", "EXIT_NEGATIVE", "EXIT_OK", "EXIT_PARTIAL", "EXIT_USAGE",
           "AliasedTone", "OutputSteps", "add_export_c_parser", "aliased_tones", "export_c_command",
           "sampled_statement"]

#: exit status: done
EXIT_OK = 0
#: exit status: ran, and the verdict is negative (simulate: failed or not shown stable; tune: not met)
EXIT_NEGATIVE = 1
#: exit status: usage or input error (the message names the option or key, the value and the fix)
EXIT_USAGE = 2
#: exit status: the numbers are written, but a printout or a figure failed (stderr says which)
EXIT_PARTIAL = 3
#: exit status of ``certify``: no design is unstable, but at least one is neither proved nor refuted
EXIT_INCONCLUSIVE = 4

T = TypeVar("T")


#: the options whose values are files a command writes, and those that are folders
OUTPUT_FILES = ("json", "png", "csv")
OUTPUT_FOLDERS = ("out", "output")


def check_output_paths(args: argparse.Namespace) -> None:
    """Refuse, before any work, an output path that cannot be written.

    A path under an existing *file* (``--json out/file.txt/x.json``), a file option naming an
    existing folder, or a folder that cannot be created or written is an input error naming
    the option, so that a long run never ends by losing its numbers.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line; the options of :data:`OUTPUT_FILES` and :data:`OUTPUT_FOLDERS`
        it has are checked.

    Raises
    ------
    QuietloopError
        For the first path that cannot be written.
    """
    for name in (*OUTPUT_FILES, *OUTPUT_FOLDERS):
        value = getattr(args, name, None)
        if not isinstance(value, str | Path) or not str(value):
            continue
        option = "--" + name
        path = Path(value)
        if name in OUTPUT_FILES and path.is_dir():
            raise QuietloopError(invalid(option, str(value), "is a folder, not a file",
                                         "give a file name, e.g. out/result.json"))
        folder = path if name in OUTPUT_FOLDERS else path.parent
        probe = folder
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if probe.exists() and not probe.is_dir():
            raise QuietloopError(invalid(option, str(value), f"lies under {probe}, which is a file",
                                         "choose a path in a folder"))
        if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
            raise QuietloopError(invalid(option, str(value), f"cannot be written ({probe} is not "
                                         "writable)", "choose a folder you can write to"))


class OutputSteps:
    """The rule of every command: numbers first; a failed printout or figure loses nothing.

    Write the numbers (JSON, TOML, CSV) with :meth:`write`: an unwritable path is an
    input error naming the option.  Then run each printout and figure through
    :meth:`attempt`: if it raises, the failure is reported on stderr with the exception's
    message, the command goes on with its next step, and :meth:`status` returns
    :data:`EXIT_PARTIAL` in place of the command's own status.

    Parameters
    ----------
    command : str
        Sub-command name, for the messages (``"certify"``).
    verdict_first : bool, optional
        False (default): :data:`EXIT_PARTIAL` replaces both :data:`EXIT_OK` and
        :data:`EXIT_NEGATIVE`.  True (``certify``): it replaces :data:`EXIT_OK` only, so a
        negative or inconclusive verdict keeps its own status even when a figure failed.
    """

    def __init__(self, command: str, *, verdict_first: bool = False) -> None:
        self.command = command
        self.verdict_first = verdict_first
        self.failed: list[str] = []

    def write(self, option: str, path: str | Path, writer: Callable[[Path], Any]) -> Path:
        """Write numbers to ``path`` with ``writer(path)``, creating its folder; an OSError is the
        user's input error.

        Parameters
        ----------
        option : str
            The option that gave the path (``"--json"``), named in the error.
        path : str or Path
            Where to write.
        writer : callable
            ``writer(Path)`` writes the file (its return value is ignored).

        Returns
        -------
        Path
            ``path``.

        Raises
        ------
        ParameterError
            When the file or its folder cannot be written (e.g. no permission, or a file
            where a folder should be).
        """
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)  # e.g. out/ on a fresh checkout
            writer(path)
        except OSError as exc:
            raise ParameterError(invalid(option, str(path), f"cannot be written ({exc})",
                                         "give a path in a writable folder")) from exc
        return path

    def attempt(self, what: str, step: Callable[..., T], *args: Any, **kwargs: Any) -> T | None:
        """Run a printout or a figure; if it fails, say so on stderr and go on.

        Parameters
        ----------
        what : str
            What the step makes, for the message (``"figure out/certificate.png"``).
        step : callable
            The step.
        *args, **kwargs
            Passed to ``step``.

        Returns
        -------
        object or None
            What ``step`` returned; None when it failed.
        """
        try:
            return step(*args, **kwargs)
        except Exception as exc:  # the rule: a printout or a figure never loses the numbers
            self.failed.append(what)
            status = (f"exit status {EXIT_PARTIAL} unless the verdict's is {EXIT_NEGATIVE} or "
                      f"{EXIT_INCONCLUSIVE}" if self.verdict_first else f"exit status {EXIT_PARTIAL}")
            print(f"quietloop {self.command}: error: the {what} failed "
                  f"({type(exc).__name__}: {exc}); the numbers already written are kept, going on "
                  f"({status})", file=sys.stderr, flush=True)
            return None

    def status(self, code: int = EXIT_OK) -> int:
        """The exit status: ``code``, or :data:`EXIT_PARTIAL` once a step has failed.

        Parameters
        ----------
        code : int, optional
            The command's own status (0; 1 for a negative verdict; 4 for ``certify``'s
            inconclusive one).

        Returns
        -------
        int
            :data:`EXIT_PARTIAL` when a step failed and ``code`` is 0 (or 1, unless
            ``verdict_first``); otherwise ``code``.
        """
        replaced = (EXIT_OK,) if self.verdict_first else (EXIT_OK, EXIT_NEGATIVE)
        return EXIT_PARTIAL if self.failed and code in replaced else code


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
    from .._signal_base import SumSignal
    from .._signal_tones import BandLimitedNoise, Sinusoids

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
    from .._uncertainty import ParameterBox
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
        return (f"{head} UNSTABLE, proved: at {w['params']} {w['outside']} eigenvalue(s) lie "
                f"outside the unit disk (spectral radius {w['spectral_radius']:.6g}).")
    return f"{head} not decided ({cert.reason}); not proved stable."


def add_export_c_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``export-c`` sub-command to an ``add_subparsers()`` object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers(...)``.

    Returns
    -------
    argparse.ArgumentParser
        The sub-parser (its ``func`` default is :func:`export_c_command`).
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
    p.set_defaults(func=export_c_command)
    return p


def export_c_command(args: argparse.Namespace) -> int:
    """Run ``export-c``; returns 0 (files written; stability and aliasing warnings go to stderr).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by the parser of :func:`add_export_c_parser`.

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
    from .._scenario_file import load_scenario
    from ..deploy._codegen import export_c
    from ..deploy._controller import SamplePolicy
    from ..deploy._law import HOLD_CONVENTION, DiscretizationWarning
    from ..deploy._sampled_loop import controller_from_scenario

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
