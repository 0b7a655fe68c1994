"""The tuner's runs on the campaigns' executors: the same result in this process, on local
worker processes and on a real Dask distributed cluster (scheduler and workers on 127.0.0.1).

The problem is test_design's tiny one (two free parameters, filter orders 1 and 2, two starts,
the global phase and a polish run: nine jobs) with the real certifier, which alone travels
to the workers (a stand-in object cannot); it takes a few seconds each way.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quietloop._errors import ParameterError, QuietloopError
from quietloop._scenario._scenario_file import dump_scenario_toml, scenario_from_dict
from quietloop.campaign import DaskExecutor, LocalExecutor, SerialExecutor
from quietloop.cli import main
from quietloop.tuning import load_design, tune
from quietloop.tuning._result import law_dict
from test_design import BASE, FastStandIn

distributed = pytest.importorskip("distributed")

DESIGN = """
[design]
band = [100.0, 300.0]
starts = 2
max_evaluations = 10
polish = 1
global = { evaluations = 10, points = 1 }

[design.free]
alpha = [0.5, 8.0]
filter.mu = [0.01, 1.0]
filter.r = [1, 2]

[design.objective]
outputs = { e1 = 1.0 }

[design.constraints]
decay_rate = 0.5
disturbance = { max = 0.5, omega = 1.0 }
"""


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None) as c:
        yield c


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    """The design file, and its scenario and spec as the command line loads them."""
    path = tmp_path_factory.mktemp("tune") / "tiny.toml"
    path.write_text(dump_scenario_toml(scenario_from_dict(BASE)) + DESIGN)
    return (path, *load_design(path))


@pytest.fixture(scope="module")
def reference(problem):
    """The tune in this process (workers=1)."""
    _, scenario, spec = problem
    return tune(scenario, spec, workers=1, progress=False)


def assert_same_tune(a, b):
    """The same tune: runs, laws, merit histories, candidates and status.

    The merit histories are compared to 1e-12: on the lowest supported numpy (1.26) the same
    start run has given merits that differ in the last digit (1.5503568244624057 against
    ...4060, test_design), which depends on the process, not on the executor; with the current
    versions they are equal to the last digit, and so are the laws.
    """
    assert b.status == a.status
    assert [(r.r, r.start, r.polished, r.from_global) for r in b.runs] == \
        [(r.r, r.start, r.polished, r.from_global) for r in a.runs]
    assert [len(r.history) for r in b.runs] == [len(r.history) for r in a.runs]
    for ra, rb in zip(a.runs, b.runs, strict=True):
        np.testing.assert_allclose(rb.history, ra.history, rtol=1e-12, atol=0)
    assert b.best_run == a.best_run and b.optima == a.optima
    assert b.global_evaluations == a.global_evaluations and b.evaluations == a.evaluations
    la, lb = law_dict(a.tuned.law), law_dict(b.tuned.law)
    np.testing.assert_allclose([lb["alpha"], *lb["D"], lb["filter"]["mu"]],
                               [la["alpha"], *la["D"], la["filter"]["mu"]], rtol=1e-12, atol=0)
    assert lb["filter"]["r"] == la["filter"]["r"] and lb["estimator"] == la["estimator"]
    assert [c["run"] for c in b.candidates] == [c["run"] for c in a.candidates]


def test_the_problem_has_jobs_to_spread(reference):
    # two filter orders: the global phase's two jobs, then 2 x 2 starts and the global points,
    # then a polish run; the runs are in job order, r = 1 first (the costliest go first)
    runs = reference.runs
    assert [r.r for r in runs if not r.from_global and not r.polished] == [1, 1, 2, 2]
    assert any(r.from_global for r in runs) and runs[-1].polished
    assert reference.executor == "this process" and reference.to_dict()["executor"] == "this process"


def test_local_and_dask_executors_give_the_result_of_this_process(problem, reference, cluster):
    _, scenario, spec = problem
    with LocalExecutor(2) as ex:
        local = tune(scenario, spec, progress=False, executor=ex)
    assert_same_tune(reference, local)
    assert local.executor == ex.description and local.workers == 2
    with DaskExecutor(cluster.scheduler_address, timeout=10) as ex:
        dask = tune(scenario, spec, progress=False, executor=ex)
    assert_same_tune(reference, dask)
    assert dask.executor == f"dask {cluster.scheduler_address}" and dask.workers == 2
    assert dask.to_dict()["executor"] == dask.executor
    assert f"on 2 worker(s) (dask {cluster.scheduler_address})" in dask.format()
    # the default local pool (no executor): the same again
    pool = tune(scenario, spec, workers=2, progress=False)
    assert_same_tune(reference, pool)
    assert pool.executor == "local (2 processes)"


def test_cli_on_the_cluster_writes_where_the_runs_went(problem, reference, cluster, tmp_path,
                                                        capsys, monkeypatch):
    import importlib

    report = importlib.import_module("quietloop.tuning")  # the face the command line reads
    monkeypatch.setattr(report, "certified_limits", lambda scenario, law: {})  # not under test
    path = problem[0]
    js = tmp_path / "t.json"
    code = main(["tune", str(path), "--scheduler", cluster.scheduler_address, "--json", str(js),
                 "--out", str(tmp_path), "--quiet"])
    data = json.loads(js.read_text())
    assert code == {"met": 0, "infeasible": 1, "undecided": 4}[reference.status]
    assert data["status"] == reference.status
    assert data["executor"] == f"dask {cluster.scheduler_address}" and data["workers"] == 2
    for run, mine in zip(data["runs"], reference.runs, strict=True):
        np.testing.assert_allclose(run["history"], mine.history, rtol=1e-12, atol=0)
    captured = capsys.readouterr()
    assert f"the runs go to dask {cluster.scheduler_address}" in captured.err
    assert f"(dask {cluster.scheduler_address})" in captured.out
    # --executor dask with the address: the same
    assert main(["tune", str(path), "--executor", "dask", "--scheduler", cluster.scheduler_address,
                 "--out", str(tmp_path), "--quiet"]) == code


def test_cli_front_on_the_cluster_is_the_local_front(problem, cluster, tmp_path):
    # every tune of --pareto goes to the cluster (one executor for them all), and the front is
    # the same
    def front(*more):
        js = tmp_path / "p.json"
        code = main(["tune", str(problem[0]), "--pareto", "band_peak:e1", "band_peak:u",
                     "--levels", "1", "--json", str(js), "--out", str(tmp_path), "--quiet", *more])
        data = json.loads(js.read_text())
        for point in data["points"] + data["infeasible"]:
            point.pop("seconds")
        return code, data

    here = front("--workers", "1")
    assert here[1]["points"]  # a front to compare
    assert front("--scheduler", cluster.scheduler_address) == here


@pytest.mark.parametrize("argv, words", [
    (["--executor", "dask"], ["--executor='dask'", "needs --scheduler"]),
    (["--executor", "local", "--scheduler", "tcp://127.0.0.1:1"], ["--scheduler=", "--executor dask"]),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], ["--workers=2", "local cores"]),
    (["--scheduler", "tcp://127.0.0.1:1", "--timeout", "0.5"],
     ["scheduler='tcp://127.0.0.1:1': did not answer within 0.5 s"]),
])
def test_cli_bad_executor_options_are_usage_errors(problem, tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    assert main(["tune", str(problem[0]), "--out", str(out), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words) and "Fix:" in err, err
    assert not out.exists()  # nothing written, no run made


def test_api_refuses_what_an_executor_cannot_run(problem):
    _, scenario, spec = problem
    with pytest.raises(ParameterError, match=r"executor=.*has no map"):
        tune(scenario, spec, progress=False, executor=object())
    with pytest.raises(ParameterError, match=r"certifier=.*runs in this process only"):
        tune(scenario, spec, progress=False, executor=SerialExecutor(), certifier=FastStandIn())
    with pytest.raises(ParameterError, match=r"workers=2.*without an executor"):
        tune(scenario, spec, progress=False, executor=SerialExecutor(), workers=2)
    with pytest.raises(ParameterError, match=r"scheduler='tcp://127.0.0.1:1'.*did not answer"):
        tune(scenario, spec, progress=False, executor=DaskExecutor("tcp://127.0.0.1:1", timeout=0.5))


def test_map_keeps_job_order_and_names_a_failed_job(cluster):
    jobs = [(float(x),) for x in range(6)]
    want = [math.sqrt(x) for (x,) in jobs]
    bad = [(4.0,), (-1.0,), (9.0,)]
    with SerialExecutor() as serial, LocalExecutor(2) as local, \
            DaskExecutor(cluster.scheduler_address, retries=0) as dask:
        for ex, where in ((serial, "in this process"), (local, "in a local worker process"),
                          (dask, f"on the Dask cluster {cluster.scheduler_address}")):
            assert list(ex.map(math.sqrt, jobs, order=[5, 4, 3, 2, 1, 0])) == want
            results = ex.map(math.sqrt, bad, labels=["a", "b", "c"])
            assert next(results) == 2.0
            with pytest.raises(QuietloopError) as info:
                next(results)
            text = str(info.value)
            assert "job 2 of 3 (b) of sqrt failed " + where in text, text
            assert "ValueError" in text and "Fix:" in text
            with pytest.raises(ParameterError, match="order="):
                ex.map(math.sqrt, jobs, order=[0, 0, 1, 2, 3, 4])
