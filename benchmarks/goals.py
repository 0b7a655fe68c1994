"""The speed goals, each measured figure beside the figure it replaced, and every run kept.

``make bench`` ends with ``python benchmarks/goals.py``: it reads what the benchmarks of this
run wrote (``interactive_results.json``, ``results.json``, ``tune_wall.json``) and prints one
table.  ``--tune`` first runs ``quietloop tune tune_paper`` (the shipped spec, every core) and
times it, wall and CPU, with its certified band-worst e3 (``tune_wall.json``).  Each figure
is the median over every stored run of the same commit (a run's own figures are medians of
repeated calls already), so one noisy run does not make the table.

Every benchmark appends what it measured to ``benchmarks/history.jsonl``, one JSON object a
line with the time, the machine and the figures (:func:`record`), so that a run never
overwrites the evidence of an earlier one.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
HISTORY = HERE / "history.jsonl"

#: (key, what, the figure before this work, goal, unit): "now" is the issue's table
GOALS = (
    ("float_margin", "float margin estimate m* (r = 5, no decay rate)", "100-110 ms", 0.010, "s"),
    ("float_margin_decay", "float m* + decay rate beta* (r = 5)", "480-780 ms", 0.050, "s"),
    ("rigorous", "rigorous certificate, m* + beta* (slowest paper design)", "1.0-1.4 s", 0.25, "s"),
    ("worst_gain", "worst_case_gain, |w -> e3| over box x band (r = 5)", "97 ms", 0.010, "s"),
    ("tune_wall", "make tune on the paper's spec, wall on 2 cores", "~400 s CPU", 60.0, "s"),
    ("table1_ratio", "Table 1 r = 5 against the best JiTCDDE", "56x", 100.0, "x"),
    ("table1_ratio_cold", "  the same, ours as a first call (every cache emptied)", "-", 100.0, "x"),
    ("batch", "10,000 plants, Fig. 1, 20 s, wall on 2 cores", "9.8 s", 5.0, "s"),
    ("batch_first", "  the same as the first batch of a session (worker start)", "9.8 s", 5.0, "s"),
)


def record(kind: str, data: dict) -> None:
    """Append one benchmark's figures to ``history.jsonl`` (with the time and the machine).

    Parameters
    ----------
    kind : str
        Which benchmark (``"simulate"``, ``"interactive"``, ...).
    data : dict
        What it measured (JSON-able).
    """
    line = {"kind": kind, "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "commit": commit(),
            "machine": platform.machine(), "cpus": os.cpu_count(),
            "load": os.getloadavg()[0], "data": data}
    with HISTORY.open("a", encoding="utf-8") as f:
        f.write(json.dumps(line) + "\n")


def commit() -> str:
    """The checkout's commit (``+`` when the tree has changes), or ``"?"`` outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=HERE, text=True, capture_output=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"
    return head + ("+" if dirty else "")


def _history(kind: str) -> list[dict]:
    """The stored runs of one benchmark, oldest first."""
    if not HISTORY.exists():
        return []
    rows = [json.loads(line) for line in HISTORY.read_text().splitlines() if line.strip()]
    return [r for r in rows if r.get("kind") == kind]


def _over_runs(kind: str, pick) -> tuple[float | None, int]:
    """Median of ``pick(data)`` over the stored runs of the latest run's commit, and their count."""
    runs = _history(kind)
    if not runs:
        return None, 0
    same = [r for r in runs if r.get("commit") == runs[-1].get("commit")]
    values = []
    for r in same:
        try:
            v = pick(r["data"])
        except (KeyError, TypeError):
            continue
        if v is not None:
            values.append(float(v))
    return (statistics.median(values), len(values)) if values else (None, 0)


def run_tune() -> dict:
    """``quietloop tune tune_paper`` in a child process: wall and CPU time, certified e3."""
    exe = Path(sys.executable).with_name("quietloop")
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run([str(exe), "tune", "tune_paper", "--json", f"{tmp}/tune.json",
                               "--out", tmp, "--quiet"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        data = json.loads(Path(tmp, "tune.json").read_text()) if proc.returncode == 0 else {}
    tuned = data.get("tuned", {})
    out = {"wall_s": wall, "cpu_s": cpu, "returncode": proc.returncode,
           "status": data.get("status"), "objective": tuned.get("objective"),
           "objective_upper": tuned.get("objective_upper"),
           "evaluations": data.get("evaluations"), "load": os.getloadavg()[0],
           "stderr_tail": proc.stderr[-2000:] if proc.returncode else ""}
    (HERE / "tune_wall.json").write_text(json.dumps(out, indent=2))
    record("tune_wall", out)
    return out


def _load(name: str) -> dict:
    path = HERE / name
    return json.loads(path.read_text()) if path.exists() else {}


#: goal key -> (benchmark kind in the history, how to read the figure from a run's data)
PICKS = {
    "float_margin": ("interactive", lambda d: d["designs"]["proposed_r5"]["float_margin_s"]),
    "float_margin_decay": ("interactive",
                           lambda d: d["designs"]["proposed_r5"]["float_margin_decay_s"]),
    "rigorous": ("interactive", lambda d: max(v["rigorous_s"] for v in d["designs"].values())),
    "worst_gain": ("interactive", lambda d: d["designs"]["proposed_r5"]["worst_gain_s"]),
    "tune_wall": ("tune_wall", lambda d: d["wall_s"] if d.get("returncode") == 0 else None),
    "table1_ratio": ("simulate", lambda d: d["single"]["table1_r5"]["ratio"]),
    "table1_ratio_cold": ("simulate", lambda d: d["single"]["table1_r5"].get("ratio_cold")),
    "batch": ("simulate", lambda d: d["batch"]["wall_s"]),
    "batch_first": ("simulate", lambda d: d["batch"].get("first_wall_s")),
}


def measured() -> dict[str, tuple[float | None, str]]:
    """The figure of each goal: the median over the stored runs of the latest commit, with a
    note (the latest run's details)."""
    inter = _load("interactive_results.json").get("designs", {})
    sim = _load("results.json")
    tune = _load("tune_wall.json")
    out: dict[str, tuple[float | None, str]] = {}
    r5 = inter.get("proposed_r5", {})
    out["float_margin"] = (r5.get("float_margin_s"), "")
    out["float_margin_decay"] = (r5.get("float_margin_decay_s"), "")
    if inter:
        slowest = max(inter, key=lambda k: inter[k]["rigorous_s"])
        times = sorted(v["rigorous_s"] for v in inter.values())
        out["rigorous"] = (inter[slowest]["rigorous_s"],
                           f"{slowest}; median of the designs {statistics.median(times) * 1e3:.0f} ms")
    else:
        out["rigorous"] = (None, "")
    out["worst_gain"] = (r5.get("worst_gain_s"), "")
    if tune:
        upper = tune.get("objective_upper") or {}
        e3 = upper.get("e3") if isinstance(upper, dict) else upper
        out["tune_wall"] = (tune.get("wall_s"), f"CPU {tune.get('cpu_s', 0):.0f} s, certified "
                            f"e3 <= {e3 if e3 is None else f'{e3:.4g}'}, load {tune.get('load', 0):.1f}")
    else:
        out["tune_wall"] = (None, "run goals.py --tune")
    t1 = sim.get("single", {}).get("table1_r5", {})
    out["table1_ratio"] = (t1.get("ratio"), f"ours {t1['ours_s'] * 1e3:.2f} ms" if t1 else "")
    out["table1_ratio_cold"] = (t1.get("ratio_cold"), f"ours {t1['ours_cold_s'] * 1e3:.2f} ms"
                                if t1.get("ours_cold_s") else "")
    b = sim.get("batch", {})
    out["batch"] = (b.get("wall_s"), f"latest run: median of {b.get('walls_s')}" if b else "")
    out["batch_first"] = (b.get("first_wall_s"), f"latest run: median of {b.get('first_walls_s')}"
                          if b.get("first_wall_s") else "")
    for key, (kind, pick) in PICKS.items():
        value, runs = _over_runs(kind, pick)
        if value is not None:
            out[key] = (value, f"median of {runs} run(s); " + out[key][1])
    return out


def table() -> str:
    """The goals table as text."""
    got = measured()
    lines = [f"{'what':58s} {'before':>11s} {'goal':>9s} {'now':>10s}  met  note"]
    for key, what, before, goal, unit in GOALS:
        value, note = got[key]
        if value is None:
            lines.append(f"{what:58s} {before:>11s} {_fmt(goal, unit):>9s} {'-':>10s}   -   {note}")
            continue
        met = value >= goal if unit == "x" else value <= goal
        lines.append(f"{what:58s} {before:>11s} {_fmt(goal, unit):>9s} {_fmt(value, unit):>10s}  "
                     f"{'yes' if met else 'NO ':3s}  {note}")
    return "\n".join(lines)


def _fmt(value: float, unit: str) -> str:
    if unit == "x":
        return f"{value:.0f}x"
    return f"{value * 1e3:.1f} ms" if value < 1 else f"{value:.1f} s"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", action="store_true", help="time `quietloop tune tune_paper` first")
    args = ap.parse_args(argv)
    if args.tune:
        print("timing quietloop tune tune_paper ...", flush=True)
        run_tune()
    print(table())


if __name__ == "__main__":
    main()
