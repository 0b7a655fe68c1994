"""The application layer: the paper's example, its reproduction, reports and figures.

* :mod:`paper <quietloop.app._paper>` — Section 5's plant, box and designs
  (``ql.paper.table1_scenarios()``, ``ql.paper.fig1_scenario()``);
* :func:`reproduce` (:class:`Reproduction`) — Table 1 and Fig. 1 recomputed and compared
  with the printed values, :func:`run_table1_row`, :func:`run_fig1`;
* :func:`analyze` (:class:`AnalysisReport`) and :func:`certify` (:class:`CertifyReport`) —
  the analyses and the certificate of designs, with their figures.

The ``quietloop`` command line that prints and saves them is :mod:`quietloop.cli`, the layer
above this one.
"""

from . import _paper as paper
from ._paper_figures import fig1_figure
from ._plots import simulation_figure
from ._reports import AnalysisReport, CertifyReport, DesignAnalysis, analyze, certify, paper_designs
from ._reproduce import Fig1Result, Reproduction, Table1Row, reproduce, run_fig1, run_table1_row

__all__ = [
    "AnalysisReport",
    "CertifyReport",
    "DesignAnalysis",
    "Fig1Result",
    "Reproduction",
    "Table1Row",
    "analyze",
    "certify",
    "fig1_figure",
    "paper",
    "paper_designs",
    "reproduce",
    "run_fig1",
    "run_table1_row",
    "simulation_figure",
]
