"""Campaigns: Monte Carlo and grid sweeps of a scenario, resumable, local or on Dask.

:func:`simulate_batch` runs one design on many plants of the box on a shared
grid (the fast path every campaign point goes through); its worker processes are kept for
the next batch of the session, and :func:`shutdown_workers` ends them.

A campaign (:class:`Campaign`, from a TOML file with :func:`load_campaign`;
format in :mod:`quietloop.campaign._file`) samples the box Xi with a seed and
sweeps any scenario entry on a grid.  :func:`run_campaign` computes its
points chunk by chunk on an executor (:class:`LocalExecutor`,
:class:`DaskExecutor`, :class:`SerialExecutor`) into a SQLite store
(:mod:`quietloop.campaign._store`) that a rerun resumes, and returns a
:class:`CampaignSummary` (fraction unstable, worst points, error quantiles,
``.figures()``, ``.plot(ax=None)``).

Example
-------
>>> from quietloop.campaign import Campaign, SerialExecutor, run_campaign
>>> from quietloop._scenario._scenario_file import packaged_scenario
>>> c = Campaign.build(packaged_scenario("fig1"), samples=4, seed=1, chunk_size=2,
...                    t_final=2.0, dt=1e-3)                       # doctest: +SKIP
>>> run_campaign(c, "out/c.sqlite", SerialExecutor()).fraction_unstable  # doctest: +SKIP
"""

from ._batch import BatchResult, shutdown_workers, simulate_batch, stability_verdict
from ._dask import DaskExecutor
from ._executors import Executor, SerialExecutor
from ._file import PACKAGED_CAMPAIGNS, campaign_from_dict, load_campaign
from ._local import LocalExecutor
from ._point import result_fields, run_chunk, run_point
from ._runner import run_campaign
from ._spec import Campaign, Chunk, Point, PointOptions, apply_overrides
from ._store import CampaignStore, StoreContents, check_store, load_trajectory, read_store
from ._summary import CampaignSummary

__all__ = [
    "PACKAGED_CAMPAIGNS",
    "BatchResult",
    "Campaign",
    "CampaignStore",
    "CampaignSummary",
    "Chunk",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "Point",
    "PointOptions",
    "SerialExecutor",
    "StoreContents",
    "apply_overrides",
    "campaign_from_dict",
    "check_store",
    "load_campaign",
    "load_trajectory",
    "read_store",
    "result_fields",
    "run_campaign",
    "run_chunk",
    "run_point",
    "shutdown_workers",
    "simulate_batch",
    "stability_verdict",
]
