"""Killed with SIGKILL in the middle of a campaign, the same command resumes it exactly."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quietloop.campaign import SerialExecutor, load_campaign, read_store, run_campaign

pytestmark = pytest.mark.skipif(os.name != "posix", reason="needs SIGKILL and process groups")

CAMPAIGN = """\
[campaign]
name = "killme"
scenario = "fig1"
samples = 40
seed = 11
chunk_size = 2
t_final = 2.0
dt = 2e-4
late_window = [1.0, 2.0]

[campaign.box]
q3 = [-3.0, 0.1]
"""


def _chunks_done(store: Path) -> dict[int, tuple[str, float]]:
    """Completed chunks seen by a read-only reader (empty while the store is being created)."""
    if not store.exists():
        return {}
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=1) as conn:
            rows = conn.execute("SELECT chunk, run_id, finished FROM chunks").fetchall()
    except sqlite3.Error:
        return {}
    return {c: (r, f) for c, r, f in rows}


def test_sigkill_then_rerun_resumes_without_loss_or_duplicates(tmp_path):
    spec = tmp_path / "killme.toml"
    spec.write_text(CAMPAIGN)
    campaign = load_campaign(spec)
    store, out = tmp_path / "store.sqlite", tmp_path / "out"
    cmd = [sys.executable, "-m", "quietloop.cli", "campaign", str(spec), "--store", str(store),
           "--out", str(out), "--workers", "1", "--no-progress", "--no-plot"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not _chunks_done(store):
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no chunk stored within 60 s"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        try:  # the worker process it left behind
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.stderr.close()
    first = _chunks_done(store)
    assert 1 <= len(first) < campaign.n_chunks, "killed too late: every chunk was already done"
    assert not out.exists()  # it died before writing its summary

    rerun = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{campaign.n_points} of {campaign.n_points} points" in rerun.stdout

    contents = read_store(store)
    idx = contents.columns["idx"]
    assert sorted(idx) == list(range(campaign.n_points)) and len(set(idx)) == idx.size
    after = {c["chunk"]: (c["run_id"], c["finished"]) for c in contents.chunks}
    assert sorted(after) == list(range(campaign.n_chunks))
    for chunk, stamp in first.items():  # not recomputed: same run, same time
        assert after[chunk] == stamp
    second_run = {after[c][0] for c in after if c not in first}
    assert len(second_run) == 1 and second_run.isdisjoint({r for r, _ in first.values()})
    assert len(contents.runs) == 2 and contents.runs[0]["finished"] is None

    reference = tmp_path / "uninterrupted.sqlite"
    run_campaign(campaign, reference, SerialExecutor(), progress=False)
    ref = read_store(reference)
    for name in ref.columns:
        x, y = contents.columns[name], ref.columns[name]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert list(x) == list(y), name
