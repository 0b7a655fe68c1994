"""Moved: the analyze report is now :mod:`quietloop.report`, in the application layer.

It draws on the paper's data and on every analysis, so it sits above them; importing it from
here would make the analysis layer import upward.
"""

from ..errors import QuietloopError


class MovedError(QuietloopError, ImportError):
    """A name that moved to another module."""


raise MovedError(
    "quietloop.analysis.report moved to quietloop.report (analyze, certify, paper_designs, "
    "AnalysisReport). Fix: `from quietloop.report import analyze`."
)
