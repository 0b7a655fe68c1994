"""What every ``quietloop`` command shares: the exit statuses and the rule of its outputs.

The rule, :class:`OutputSteps`: the numbers are written first (JSON, TOML, CSV), and a printout
or a figure that fails is reported on stderr and turns the exit status into
:data:`EXIT_PARTIAL` (3) instead of losing what was computed (for ``certify``, only when every
verdict is robustly stable: 1 and :data:`EXIT_INCONCLUSIVE` (4) keep their status).  Every
output path is checked before the work (:func:`check_output_paths`), so that a long run never
ends by losing its numbers.  :func:`write_json`, :func:`save_figure` and :func:`progress` are
the small writers the commands use.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from .._errors import ParameterError, QuietloopError, invalid
from .._lib import dumps as strict_dumps

__all__ = ["EXIT_INCONCLUSIVE", "EXIT_NEGATIVE", "EXIT_OK", "EXIT_PARTIAL", "EXIT_USAGE",
           "OUTPUT_FILES", "OUTPUT_FOLDERS", "OutputSteps", "check_output_paths", "progress",
           "save_figure", "write_json"]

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


def progress(msg: str) -> None:
    """A progress line on stderr (``... msg``).

    Parameters
    ----------
    msg : str
    """
    print(f"... {msg}", file=sys.stderr, flush=True)


def write_json(data: Any) -> Callable[[Path], Any]:
    """A writer for :meth:`OutputSteps.write`: ``data`` as indented strict JSON.

    Parameters
    ----------
    data : object
        JSON-able data; a non-finite number is written ``null`` (no NaN or Infinity).

    Returns
    -------
    callable
        ``writer(path)``.
    """
    return lambda path: path.write_text(strict_dumps(data, indent=2))


def save_figure(figure: Callable[[], Any], path: Path, dpi: int = 110) -> Path:
    """Draw ``figure()`` and save it at ``path`` (its folder made if missing).

    Parameters
    ----------
    figure : callable
        Returns a matplotlib Figure.
    path : Path
    dpi : int, optional

    Returns
    -------
    Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    figure().savefig(path, dpi=dpi)
    return path
