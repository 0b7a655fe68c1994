"""The ``quietloop`` command line.

Commands: ``quietloop reproduce``, ``simulate FILE``, ``analyze [FILE]``, ``certify [FILE ...]``,
``campaign FILE``, ``export-c FILE``, ``tune FILE`` and ``designer [FILE]`` (the interactive
design page); ``quietloop COMMAND --help`` describes each.

Every command writes its numbers first (JSON, TOML, CSV, C files) and prints and draws after:
a printout or a figure that fails is reported on stderr with the exception's message, the
command goes on with what it can still do, and the exit status says so.

Exit status:

* 0: done (certify: every design is proved robustly stable over its box).
* 1: ran, and the verdict is negative (simulate: the run failed or the loop is not shown
  stable; tune: the spec is not met; certify: a design is unstable, with a witness in its box).
* 2: usage or input error; the message names the option or key, the value and the fix.
* 3: the numbers are written, but a printout or a figure failed (stderr says which and why);
  read the verdict from the numbers. For certify, 3 only replaces 0: an unstable or
  inconclusive verdict keeps its status 1 or 4, since the verdict matters more than a figure.
* 4: ran, and the verdict is undecided (certify: no design is unstable, but at least one is
  inconclusive, neither proved nor refuted).
"""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
from collections.abc import Sequence

from .._errors import QuietloopError
from .._version import __version__
from . import _analyze, _campaign, _certify, _designer, _export, _reproduce, _simulate, _tune
from ._output import EXIT_USAGE, check_output_paths

__all__ = ["COMMANDS", "EXIT_STATUS_HELP", "build_parser", "main"]

#: the command modules, in the order of ``--help``: each has ``add_parser(subparsers)``, which
#: registers its sub-command with its handler as ``func`` (a new command is a new module here)
COMMANDS = (_reproduce, _simulate, _analyze, _certify, _campaign, _export, _tune, _designer)


def _plain_text(text: str) -> str:
    """reST markup of a docstring removed for the terminal: ``x`` and :role:`x` become x.

    Parameters
    ----------
    text : str
        A docstring (or part of one).

    Returns
    -------
    str
    """
    text = re.sub(r":[\w.:-]+:`~?([^`<]*?)\s*(?:<[^>]*>)?`", r"\1", text)
    return text.replace("``", "")


_DOC, _, _STATUS = (__doc__ or "").partition("\nExit status:\n")  # (no docstring under -OO)
_DESCRIPTION = _plain_text(_DOC).strip()
#: the exit-status list of the module docstring, the epilog of every command's ``--help``
EXIT_STATUS_HELP = "exit status:\n" + _plain_text(_STATUS).strip()


class _HelpFormatter(argparse.HelpFormatter):
    """Fills each paragraph of a description or epilog on its own; "* " items stay list items."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        lines: list[str] = []
        for para in re.split(r"\n\s*\n", text.strip()):
            for item in re.split(r"\n(?=\s*\* )", para):
                hang = "  " if item.lstrip().startswith("* ") else ""
                lines.append(textwrap.fill(" ".join(item.split()), width, initial_indent=indent,
                                           subsequent_indent=indent + hang))
            lines.append("")
        return "\n".join(lines).rstrip()


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests).

    Returns
    -------
    argparse.ArgumentParser
        Its description is the module docstring without reST markup; every command's
        ``--help`` ends with the exit statuses.
    """
    p = argparse.ArgumentParser(prog="quietloop", description=_DESCRIPTION,
                                epilog=EXIT_STATUS_HELP, formatter_class=_HelpFormatter)
    p.add_argument("--version", action="version", version=f"quietloop {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    for command in sub.choices.values():  # one exit-status list, one way of wrapping text
        command.epilog = f"{command.epilog}\n\n{EXIT_STATUS_HELP}" if command.epilog else EXIT_STATUS_HELP
        command.formatter_class = _HelpFormatter
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (see the module docstring: 0 to 4).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        2 on a usage or input error; otherwise the command's status.
    """
    from threadpoolctl import threadpool_limits

    args = build_parser().parse_args(argv)
    try:
        # the matrices here are small: one BLAS thread is fastest and avoids oversubscription
        with threadpool_limits(1):
            check_output_paths(args)  # before the work: a long run never loses its numbers
            return args.func(args)
    except QuietloopError as exc:
        print(f"quietloop {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
