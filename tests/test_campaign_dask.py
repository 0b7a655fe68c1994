"""Campaigns on a real Dask distributed cluster (scheduler and workers on 127.0.0.1)."""

from __future__ import annotations

import functools
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quietloop._errors import ParameterError
from quietloop.campaign import (
    DaskExecutor,
    LocalExecutor,
    load_campaign,
    read_store,
    run_campaign,
    run_point,
)
from quietloop.cli import main as quietloop_main

distributed = pytest.importorskip("distributed")
cloudpickle = pytest.importorskip("cloudpickle")

TINY = Path(__file__).with_name("campaign_tiny.toml")


def campaign_main(argv):
    """``quietloop campaign ARGS`` through the real command line."""
    return quietloop_main(["campaign", *argv])


def same_columns(a, b):
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        x, y = a.columns[name], b.columns[name]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert list(x) == list(y), name


def dying_point(marker_dir: str, scenario, point, options):
    """run_point, except that the worker dies the first time it is half-way through chunk 1 or 4."""
    chunk = point.index // 2
    marker = Path(marker_dir) / f"chunk{chunk}"
    if chunk in (1, 4) and point.index % 2 == 1 and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(17)  # the worker dies mid-chunk, without any cleanup
    return run_point(scenario, point, options)


@pytest.fixture(scope="module")
def cluster():
    # the point functions of this module travel by value: workers need not import it
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None) as c:
        yield c
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny campaign on the default executor: the local cores."""
    path = tmp_path_factory.mktemp("ref") / "local.sqlite"
    with LocalExecutor(2) as ex:
        run_campaign(load_campaign(TINY), path, ex, progress=False)
    return read_store(path)


def test_dask_and_local_give_identical_results(cluster, reference, tmp_path):
    path = tmp_path / "dask.sqlite"
    with DaskExecutor(cluster.scheduler_address, timeout=10) as ex:
        summary = run_campaign(load_campaign(TINY), path, ex, progress=False)
    contents = read_store(path)
    same_columns(contents, reference)
    assert summary.completed == 12
    assert contents.runs[0]["executor"] == f"dask {cluster.scheduler_address}"
    assert len({c["worker"] for c in contents.chunks}) == 2  # both workers took chunks


def test_a_worker_dying_mid_chunk_has_its_chunk_retried(cluster, reference, tmp_path):
    markers = tmp_path / "markers"
    markers.mkdir()
    path = tmp_path / "dask.sqlite"
    with DaskExecutor(cluster.scheduler_address, timeout=10) as ex:
        run_campaign(load_campaign(TINY), path, ex, progress=False,
                     point_function=functools.partial(dying_point, str(markers)))
    assert sorted(p.name for p in markers.iterdir()) == ["chunk1", "chunk4"]  # two deaths
    contents = read_store(path)
    assert list(contents.columns["idx"]) == list(range(12))
    same_columns(contents, reference)
    deaths = {int(p.read_text()) for p in markers.iterdir()}
    workers = {c["chunk"]: int(c["worker"].rsplit(":", 1)[1]) for c in contents.chunks}
    assert workers[1] not in deaths and workers[4] not in deaths  # redone by a live worker


def test_unreachable_scheduler_is_a_clear_error_and_writes_nothing(tmp_path, capsys):
    store, out = tmp_path / "sub" / "s.sqlite", tmp_path / "out"
    start = time.perf_counter()
    code = campaign_main([str(TINY), "--store", str(store), "--out", str(out), "--scheduler",
                          "tcp://127.0.0.1:1", "--timeout", "2", "--no-progress"])
    elapsed = time.perf_counter() - start
    assert code == 2
    err = capsys.readouterr().err
    assert "scheduler='tcp://127.0.0.1:1': did not answer within 2 s" in err and "Fix:" in err
    assert 1.5 < elapsed < 6
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match=r"did not answer within 0\.5 s"):
        run_campaign(load_campaign(TINY), store, DaskExecutor("127.0.0.1:1", timeout=0.5),
                     progress=False)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ParameterError, match="timeout=0"):
        DaskExecutor("tcp://127.0.0.1:1", timeout=0)
