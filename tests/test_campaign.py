"""Campaigns: file format and validation, points and seeds, the store, summary, CLI, local cores."""

from __future__ import annotations

import functools
import json
import os
import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from quietloop._errors import ParameterError, QuietloopError, ScenarioError
from quietloop._scenario._scenario_file import dump_scenario_toml, packaged_scenario, scenario_to_dict
from quietloop.campaign import (
    PACKAGED_CAMPAIGNS,
    Campaign,
    CampaignStore,
    CampaignSummary,
    LocalExecutor,
    SerialExecutor,
    apply_overrides,
    check_store,
    load_campaign,
    load_trajectory,
    read_store,
    run_campaign,
    run_point,
)
from quietloop.campaign._point import run_points
from quietloop.cli import main as quietloop_main
from quietloop.simulation._batch import ENVELOPE_GROWTH

TINY = Path(__file__).with_name("campaign_tiny.toml")


def campaign_main(argv):
    """``quietloop campaign ARGS`` through the real command line."""
    return quietloop_main(["campaign", *argv])


def same_columns(a, b, skip=()):
    """Bitwise equality of two stores' result columns (NaN equal to NaN)."""
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        if name in skip:
            continue
        x, y = a.columns[name], b.columns[name]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert list(x) == list(y), name


def write_campaign(folder: Path, body: str, name: str = "c.toml") -> Path:
    path = folder / name
    path.write_text("[campaign]\n" + body)
    return path


@pytest.fixture(scope="module")
def tiny():
    return load_campaign(TINY)


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory, tiny):
    """The tiny campaign computed once, in this process."""
    path = tmp_path_factory.mktemp("tiny") / "store.sqlite"
    summary = run_campaign(tiny, path, SerialExecutor(), progress=False)
    return path, summary


# ------------------------------------------------------------------ format and points
def test_tiny_file_gives_the_product_of_grid_and_samples(tiny):
    assert tiny.name == "tiny"
    assert (tiny.n_grid, tiny.samples, tiny.n_points, tiny.n_chunks) == (2, 6, 12, 6)
    assert tiny.box_names == ("q3", "q2", "q1", "q0")  # the scenario's order, q3 widened
    assert tiny.base_scenario.box.intervals["q3"] == (-3.0, 0.1)
    assert tiny.base_scenario.t_final == 2.0 and tiny.base_scenario.dt == 1e-3
    p = tiny.point(8)  # grid point 1 (h = 0.05), sample 2
    assert (p.grid_index, p.grid) == (1, (("controller.estimator.h", 0.05),))
    assert dict(p.box) == dict(zip(tiny.box_names, tiny.box_samples[2], strict=True))
    assert [(c.start, c.stop) for c in tiny.chunks()][-1] == (10, 12)


def test_draw_is_the_boxs_seeded_sample(tiny):
    box = tiny.base_scenario.box
    assert np.array_equal(tiny.box_samples, box.sample(6, 7))
    again = load_campaign(TINY)
    assert again == tiny and again.campaign_hash == tiny.campaign_hash
    other = Campaign.build(tiny.scenario, samples=6, seed=8, chunk_size=2)
    assert not np.array_equal(other.box_samples, tiny.box_samples)
    assert other.scenario_hash == tiny.scenario_hash and other.campaign_hash != tiny.campaign_hash


def test_scenario_file_is_relative_to_the_campaign_file(tmp_path):
    (tmp_path / "sub").mkdir()
    scn = packaged_scenario("fig1").with_(t_final=2.0, dt=1e-3)
    (tmp_path / "sub" / "s.toml").write_text(dump_scenario_toml(scn))
    path = write_campaign(tmp_path, 'scenario_file = "sub/s.toml"\nsamples = 3\nchunk_size = 2\n'
                          '[campaign.grid]\nsignals.w.frequencies = [[400.0, 1000.0, 10000.0], '
                          "[600.0, 1000.0, 10000.0]]\n")
    c = load_campaign(path)
    assert c.name == "c" and c.grid_keys == ("signals.w.frequencies",)  # dotted TOML keys work
    assert c.point(3).grid_overrides() == {"signals.w.frequencies": [600.0, 1000.0, 10000.0]}
    summary = run_campaign(c, tmp_path / "s.sqlite", SerialExecutor(), progress=False)
    # the swept entry of the frequency list is a parameter of the influence analysis
    assert "signals.w.frequencies[0]" in summary.parameters
    assert list(summary.parameter_values["signals.w.frequencies[0]"]) == [400.0] * 3 + [600.0] * 3
    assert summary.columns["signals.w.frequencies"][3] == [600.0, 1000.0, 10000.0]


def test_packaged_campaign_loads():
    assert "fig1" in PACKAGED_CAMPAIGNS
    c = load_campaign("fig1")
    assert c.n_points == 3000 and c.options.late_window == (10.0, 20.0)


def test_apply_overrides_sets_dotted_keys_on_a_copy(tiny):
    base = tiny.scenario
    out = apply_overrides(base, {"controller.filter.mu": 0.02, "dt": 5e-4})
    assert out["controller"]["filter"]["mu"] == 0.02 and out["dt"] == 5e-4
    assert base["controller"]["filter"]["mu"] == 0.01
    with pytest.raises(ScenarioError, match=r"runs through 'controller.alpha'"):
        apply_overrides(base, {"controller.alpha.x": 1.0})


@pytest.mark.parametrize(("body", "needles"), [
    ('scenario = "fig1"\nsamples = 0\n', ["campaign.samples=0", "integer >= 1"]),
    ('scenario = "fig1"\nsamples = -5\n', ["campaign.samples=-5", "Fix:"]),
    ('scenario = "fig1"\n', ["campaign.samples", "required"]),
    ('scenario = "fig1"\nsamples = 2\nchunk_size = 0\n', ["campaign.chunk_size=0"]),
    ('scenario = "fig1"\nsamples = 2\nseed = -1\n', ["campaign.seed=-1"]),
    ('scenario = "fig1"\nsamples = 2\nsampels = 3\n', ["campaign.sampels", "allowed keys"]),
    ('samples = 2\n', ["exactly one of scenario and scenario_file"]),
    ('scenario = "nope"\nsamples = 2\n', ["campaign.scenario='nope'", "packaged"]),
    ('scenario_file = "missing.toml"\nsamples = 2\n', ["campaign.scenario_file", "does not exist"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.box]\nq9 = [0.0, 1.0]\n',
     ["campaign.box.q9", "neither a coefficient", "'q0'"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.box]\nq3 = [1.0, 0.0]\n',
     ["campaign.box.q3", "lower <= upper"]),
    ('scenario = "fig1"\nsamples = 2\nlate_window = [10, 30]\n',
     ["campaign.late_window", "after the horizon"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.grid]\n"controller.estimator.h" = []\n',
     ['campaign.grid."controller.estimator.h"', "non-empty array"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.grid]\n"controller.estimator.hh" = [1.0]\n',
     ["campaign.grid", "controller.estimator.hh"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.grid]\n"box.q3" = [[0.0, 1.0]]\n',
     ["sampled, not swept"]),
    ('scenario = "fig1"\nsamples = 2\n[campaign.grid]\n"controller.filter.mu" = [-0.01]\n',
     ["controller.filter.mu", "-0.01"]),
])
def test_bad_campaign_files_name_the_key(tmp_path, body, needles):
    with pytest.raises(ScenarioError) as info:
        load_campaign(write_campaign(tmp_path, body))
    for needle in needles:
        assert needle in str(info.value), str(info.value)


def test_bad_values_through_the_api():
    scn = packaged_scenario("fig1")
    with pytest.raises(ParameterError, match=r"campaign.samples=0: must be an integer >= 1"):
        Campaign.build(scn, samples=0)
    with pytest.raises(ScenarioError, match=r"campaign.box.x1"):
        Campaign.build(scn, samples=3, box={"x1": (0.0, 1.0)})
    with pytest.raises(ScenarioError, match=r"no box to sample"):
        Campaign.build(scn.with_(box=None), samples=3)
    with pytest.raises(ParameterError, match=r"index=12"):
        Campaign.build(scn, samples=3, chunk_size=2, grid={"t_final": [2.0, 3.0]}).point(12)


# ------------------------------------------------------------------ one point
def test_run_point_summarises_stable_and_unstable_runs(tiny):
    opts = tiny.options
    points = [tiny.point(i) for i in range(tiny.samples)]
    rows = [run_point(tiny.scenario, p, opts) for p in points]
    assert [r["index"] for r in rows] == list(range(6))
    for r, p in zip(rows, points, strict=True):
        assert r["q3"] == dict(p.box)["q3"] and r["controller.estimator.h"] == 0.04
        assert {"sup_z3", "sup_e3", "sup_u", "growth_rate", "t_end", "status"} <= set(r)
        assert "trajectory" not in r
        # the tiny campaign's box reaches q3 = -3, past where the r = 5 loop loses stability
        # (its witness at q3 = -0.926, docs/guide/certificates.md): some points stable, some not
        # stability is the spectral verdict of the point's loop; here no mode is slow enough
        # to hide, so the run's measured growth agrees with it (two methods)
        assert r["stable"] == (r["growth_rate"] <= ENVELOPE_GROWTH)
    assert any(r["stable"] for r in rows) and not all(r["stable"] for r in rows)
    stable = [r for r in rows if r["stable"]]
    assert all(np.isfinite(r["sup_e3"]) and r["t_end"] >= 2.0 - 1e-9 for r in stable)


def test_diverged_runs_are_unstable_with_their_growth_rate():
    scn = packaged_scenario("fig1").with_(t_final=4.0, dt=1e-3)
    c = Campaign.build(scn, samples=2, box={"q3": (-9.0, -8.0)}, late_window=(3.5, 4.0))
    for i in range(2):
        row = run_point(c.scenario, c.point(i), c.options)
        assert row["status"] == "diverged" and not row["stable"] and row["t_end"] < 4.0
        assert row["growth_rate"] > 1.0 and np.isnan(row["sup_e3"]) and "exceeded" in row["message"]


def test_invalid_plant_points_are_recorded_not_fatal(tmp_path):
    data = scenario_to_dict(packaged_scenario("fig1").with_(t_final=1.0, dt=1e-3))
    data["plant"].update(R=[1.0, 1.0], z0=[1.0])  # m = 1, gamma = 3: R(p) = p + r0
    data["controller"]["D"] = [2.0, 1.5, 0.9]
    del data["box"]
    c = Campaign.build(data, samples=4, seed=0, box={"r0": [-1.0, 1.0]})  # r0 < 0: not Hurwitz
    s = run_campaign(c, tmp_path / "s.sqlite", SerialExecutor(), progress=False)
    r0, status = s.columns["r0"], s.columns["status"]
    assert list(status == "invalid") == list(r0 < 0) and s.invalid == int((r0 < 0).sum()) > 0
    assert all("not Hurwitz" in m for m in s.columns["message"][r0 < 0])
    assert s.order == 3 and "sup_e2" in s.quantiles and s.stable + s.unstable + s.invalid == 4


# ------------------------------------------------------------------ store
def test_store_holds_each_point_once_with_its_chunk_and_meta(tiny, tiny_store):
    path, _ = tiny_store
    contents = read_store(path)
    assert list(contents.columns["idx"]) == list(range(12))
    assert list(contents.columns["chunk"]) == [i // 2 for i in range(12)]
    assert len({c["run_id"] for c in contents.chunks}) == 1 and len(contents.chunks) == 6
    meta = contents.meta
    assert meta["scenario_hash"] == tiny.scenario_hash and meta["seed"] == "7"
    assert json.loads(meta["scenario_json"]) == tiny.scenario and meta["code_version"]
    with sqlite3.connect(path) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_rerun_of_a_finished_store_computes_nothing(tiny, tiny_store):
    path, _ = tiny_store
    before = read_store(path).chunks
    run_campaign(tiny, path, SerialExecutor(), progress=False, run_id="second")
    after = read_store(path)
    assert after.chunks == before and len(after.runs) == 1


def test_changed_scenario_or_campaign_is_refused(tiny, tiny_store, tmp_path):
    path, _ = tiny_store
    changed = Campaign.build(apply_overrides(tiny.scenario, {"controller.alpha": 8.0}),
                             samples=6, seed=7, chunk_size=2, grid={"controller.estimator.h":
                                                                    [0.04, 0.05]},
                             late_window=(1.0, 2.0))
    with pytest.raises(ScenarioError, match=r"was made for a different scenario.*controller.*"
                       r"use a new --store path or --overwrite"):
        run_campaign(changed, path, SerialExecutor(), progress=False)
    more = Campaign.build(tiny.scenario, samples=7, seed=7, chunk_size=2,
                          grid={"controller.estimator.h": [0.04, 0.05]}, late_window=(1.0, 2.0))
    with pytest.raises(ScenarioError, match=r"different campaign.*'samples': \(6, 7\)"):
        check_store(path, more)
    assert len(read_store(path).chunks) == 6  # untouched
    small = Campaign.build(tiny.scenario, samples=1, chunk_size=1)
    copy = tmp_path / "copy.sqlite"
    copy.write_bytes(Path(path).read_bytes())
    summary = run_campaign(small, copy, SerialExecutor(), progress=False, overwrite=True)
    assert summary.completed == 1


def test_corrupted_store_is_a_clear_error(tiny, tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(ParameterError, match=r"store=.*junk.sqlite.*is not a usable quietloop "
                       r"campaign store.*Fix: give another --store path"):
        run_campaign(tiny, junk, SerialExecutor(), progress=False)
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as conn:
        conn.execute("CREATE TABLE meta (key TEXT, value TEXT)")
    with pytest.raises(ParameterError, match=r"lacks the tables \['runs', 'chunks'"):
        run_campaign(tiny, other, SerialExecutor(), progress=False)
    with pytest.raises(ParameterError, match=r"does not exist"):
        read_store(tmp_path / "none.sqlite")


def test_unwritable_store_path_is_a_clear_error(tiny, tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    target = blocker / "sub" / "store.sqlite"
    with pytest.raises(ParameterError, match=r"store=.*cannot be created: .*file.txt is not a "
                       r"folder.*Fix:"):
        run_campaign(tiny, target, SerialExecutor(), progress=False)
    with pytest.raises(ParameterError, match=r"is a folder"):
        run_campaign(tiny, tmp_path, SerialExecutor(), progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_a_store_killed_while_being_created_starts_afresh(tiny, tmp_path):
    path = tmp_path / "s.sqlite"
    sqlite3.connect(path).close()  # the file exists, its tables were never committed
    assert path.exists() and path.stat().st_size == 0
    small = Campaign.build(tiny.scenario, samples=2, chunk_size=1)
    assert run_campaign(small, path, SerialExecutor(), progress=False).completed == 2


def test_progress_bar_shows_rate_and_eta(tiny, tmp_path, capsys):
    small = Campaign.build(tiny.scenario, samples=4, chunk_size=1)
    run_campaign(small, tmp_path / "s.sqlite", SerialExecutor(), progress=True)
    err = capsys.readouterr().err
    assert "4/4" in err and "pt/s" in err and "<00:00" in err  # count, rate, elapsed<remaining


def test_a_store_in_use_is_refused(tiny, tmp_path):
    path = tmp_path / "s.sqlite"
    with CampaignStore.open(path, tiny), pytest.raises(ParameterError, match="another campaign"):
        CampaignStore.open(path, tiny)


def test_trajectories_only_when_asked(tmp_path):
    scn = packaged_scenario("fig1").with_(t_final=1.0, dt=1e-3)
    c = Campaign.build(scn, samples=3, chunk_size=2, keep_trajectories=True)
    path = tmp_path / "t.sqlite"
    run_campaign(c, path, SerialExecutor(), progress=False)
    traj = load_trajectory(path, 2)
    assert set(traj) == {"t", "u"} | {f"{s}{i}" for s in "ze" for i in range(4)}
    assert traj["t"][-1] == pytest.approx(1.0) and traj["e3"].shape == traj["t"].shape


# ------------------------------------------------------------------ summary, CLI, local cores
def test_summary_reports_and_plots(tiny_store, tmp_path):
    path, summary = tiny_store
    assert CampaignSummary.from_store(path).to_dict() == summary.to_dict()
    assert summary.completed == summary.points == 12
    assert summary.stable + summary.unstable == 12 and summary.invalid == 0
    assert summary.fraction_unstable == pytest.approx(summary.unstable / 12)
    assert summary.most_influential[0] == "q3"  # the widened interval decides stability
    worst = summary.worst_growth[0]
    assert not worst["stable"] and worst["growth_rate"] == max(summary.columns["growth_rate"])
    assert set(summary.quantiles["sup_e3"]) == {"q0.5", "q0.9", "q0.99", "max"}
    json.dumps(summary.to_dict(), allow_nan=False)
    text = summary.format()
    assert "unstable" in text and "sup_e3" in text and "largest growth rates" in text
    ax = summary.plot()  # the margin scatter on a figure not registered with pyplot
    assert ax.get_xlabel().startswith("q3") and "unstable" in ax.get_title()
    figs = summary.figures()
    assert len(figs["errors_hist"].axes) == 2 * 4 and figs["margin_scatter"].axes[0].get_xlabel()
    import matplotlib.figure

    own = matplotlib.figure.Figure().subplots()
    assert summary.plot(ax=own) is own  # one convention: .plot(ax=None) returns the axes
    for name, fig in figs.items():
        fig.savefig(tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_on_the_local_cores_matches_this_process(tiny_store, tmp_path, capsys):
    path, _ = tiny_store
    store, out = tmp_path / "cli.sqlite", tmp_path / "out"
    code = campaign_main([str(TINY), "--store", str(store), "--out", str(out), "--workers", "2",
                          "--no-progress"])
    assert code == 0
    printed = capsys.readouterr()
    assert "campaign 'tiny': 12 of 12 points" in printed.out
    # forked where this process runs no other thread, else spawned (start_method)
    assert re.search(r"local \(2 (fork|spawn) processes\)", printed.err)
    assert {p.name for p in out.iterdir()} == {"summary.json", "errors_hist.png",
                                                "margin_scatter.png"}
    a, b = read_store(store), read_store(path)
    same_columns(a, b)
    assert len({c["worker"] for c in a.chunks}) >= 1 and a.runs[0]["executor"].startswith("local")
    assert campaign_main([str(TINY), "--store", str(store), "--scheduler", "tcp://x:1",
                          "--workers", "2"]) == 2
    assert "--workers" in capsys.readouterr().err


def test_cli_errors_exit_2(tmp_path, capsys):
    bad = write_campaign(tmp_path, 'scenario = "fig1"\nsamples = 0\n')
    assert campaign_main([str(bad)]) == 2
    assert "campaign.samples=0" in capsys.readouterr().err
    assert campaign_main([str(TINY), "--workers", "0", "--store", str(tmp_path / "s")]) == 2
    assert "workers=0" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def _dying_point(marker_dir, scenario, point, options):
    """The batch path one point at a time, but the worker process dies half-way through
    chunk 2 the first time.  Its rows must equal those of whole chunks to the last bit: a
    plant's numbers do not depend on which plants share its task."""
    marker = Path(marker_dir) / "died"
    if point.index == 5 and not marker.exists():
        marker.write_text("x")
        os._exit(9)
    return run_points(scenario, [point], options)[0]


def test_a_local_worker_dying_mid_chunk_is_replaced_and_its_chunks_redone(tiny, tiny_store,
                                                                          tmp_path):
    path, _ = tiny_store
    store = tmp_path / "s.sqlite"
    with LocalExecutor(2) as ex:
        run_campaign(tiny, store, ex, progress=False,
                     point_function=functools.partial(_dying_point, str(tmp_path)))
    assert (tmp_path / "died").exists()
    same_columns(read_store(store), read_store(path))


def _crashing_point(scenario, point, options):
    raise RuntimeError(f"boom at {point.index}")


def test_a_failing_point_function_keeps_the_finished_chunks(tiny, tmp_path):
    path = tmp_path / "s.sqlite"

    with pytest.raises(QuietloopError, match=r"chunk 0 .*RuntimeError: boom at 0.*rerun"):
        run_campaign(tiny, path, SerialExecutor(), progress=False,
                     point_function=_crashing_point)
    assert read_store(path).n_rows == 0
    with pytest.raises(ParameterError, match="workers=0"):
        LocalExecutor(0)
