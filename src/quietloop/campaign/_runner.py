"""``run_campaign``: compute the missing chunks of a campaign into its store."""

from __future__ import annotations

import sys
import uuid
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import Any

from .._errors import ParameterError, invalid
from ._executors import Executor
from ._file import load_campaign
from ._local import LocalExecutor
from ._point import PointFunction, run_point
from ._spec import Campaign, Chunk, Point
from ._store import CampaignStore, check_store
from ._summary import CampaignSummary

__all__ = ["run_campaign"]


def _bar(total: int, initial: int, desc: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="pt", disable=not enabled,
                file=sys.stderr, dynamic_ncols=True, smoothing=0.1)


def run_campaign(
    campaign: Campaign | str | PathLike,
    store_path: str | PathLike,
    executor: Executor | None = None,
    progress: bool = True,
    *,
    overwrite: bool = False,
    point_function: PointFunction = run_point,
    run_id: str | None = None,
) -> CampaignSummary:
    """Run (or resume) a campaign and summarise its store.

    Parameters
    ----------
    campaign : Campaign or path
        The campaign, or a campaign file (or packaged campaign name) to load.
    store_path : path
        The SQLite store; created when missing, resumed when it holds this
        campaign (only its missing chunks are computed).
    executor : Executor, optional
        Where the chunks run (default :class:`LocalExecutor` on every core).
        It is started here, before the store is opened (a scheduler that does
        not answer leaves nothing on disk); one created here is also closed here.
    progress : bool, optional
        Show a progress bar (rate, ETA) on stderr.
    overwrite : bool, optional
        Replace an existing store instead of resuming it.
    point_function : callable, optional
        Replacement of :func:`~quietloop.campaign._point.run_point` (same
        signature, picklable; for tests and custom metrics).
    run_id : str, optional
        Identifier recorded with each chunk computed by this call (default: a UUID).

    Returns
    -------
    CampaignSummary

    Raises
    ------
    ScenarioError
        Invalid campaign, or a store made for another scenario or campaign.
    ParameterError
        Unwritable or corrupted store, scheduler not answering, bad executor settings.
    QuietloopError
        A chunk failed (the chunks stored so far are kept: rerun to resume).
    """
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    if executor is not None and not isinstance(executor, Executor):
        raise ParameterError(invalid("executor", type(executor).__name__, "is not an Executor",
                                     "pass LocalExecutor(), DaskExecutor(address) or "
                                     "SerialExecutor()"))
    if not callable(point_function):
        raise ParameterError(invalid("point_function", point_function, "is not callable",
                                     "pass a function (scenario, point, options) -> dict"))
    path = Path(store_path)
    check_store(path, campaign, overwrite)  # read-only: fail early, before any connection
    own = executor is None
    executor = LocalExecutor() if executor is None else executor
    run_id = run_id or uuid.uuid4().hex
    try:
        executor.start()
        with CampaignStore.open(path, campaign, overwrite=overwrite) as store:
            done = store.completed_chunks()
            todo = [c for c in campaign.chunks() if c.id not in done]
            if todo:
                _compute(campaign, store, executor, todo, point_function, run_id, progress)
    finally:
        if own:
            executor.close()
    return CampaignSummary.from_store(path)


def _tasks(campaign: Campaign, todo: list[Chunk]) -> Iterator[tuple[Chunk, list[Point]]]:
    for chunk in todo:
        yield chunk, campaign.chunk_points(chunk)


def _compute(campaign: Campaign, store: CampaignStore, executor: Executor, todo: list[Chunk],
             point_function: PointFunction, run_id: str, progress: bool) -> None:
    remaining = sum(c.size for c in todo)
    store.begin_run(run_id, executor.description)
    bar = _bar(campaign.n_points, campaign.n_points - remaining, f"campaign {campaign.name}",
               progress)
    try:
        outcomes = executor.run(point_function, campaign.scenario_json, _tasks(campaign, todo),
                                campaign.options)
        try:
            for chunk, out in outcomes:
                store.write_chunk(chunk, out["rows"], run_id, out.get("worker", ""))
                bar.update(chunk.size)
        finally:
            close = getattr(outcomes, "close", None)
            if close is not None:
                close()
    finally:
        bar.close()
    store.finish_run(run_id)
