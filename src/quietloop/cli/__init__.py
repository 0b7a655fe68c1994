"""The ``quietloop`` command line, the top layer of the package.

* :func:`main` — the entry point of the ``quietloop`` console script (and of ``python -m
  quietloop.cli``); returns the exit status;
* :func:`build_parser` — its argument parser (for documentation and tests).

Each command is a module of this package with ``add_parser(subparsers)``, which registers the
sub-command and its handler, and the handler itself (``quietloop simulate`` is ``_simulate``);
a new command is a new module, added to ``COMMANDS`` in ``_main``.  The exit statuses and the
rule every command follows (the numbers written first; a failed printout or figure reported,
not fatal) live in ``_output``.  The commands drive the packages below (the application layer,
the designer, tuning, campaigns, deployment, analysis); nothing in the package imports this one.
"""

from ._main import build_parser, main

__all__ = ["build_parser", "main"]
