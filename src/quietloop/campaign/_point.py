"""One campaign point: build the scenario there, simulate, summarise.

:func:`run_point` is pure and picklable (module level, plain arguments): the
executors send it to worker processes and Dask workers as is.
"""

from __future__ import annotations

import io
import json
import os
import socket
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .._errors import ParameterError
from .._model import summary_outputs
from .._scenario import scenario_from_dict
from ..analysis import loop_stability
from ._spec import Point, PointOptions, apply_overrides

__all__ = ["PointFunction", "result_fields", "run_chunk", "run_point", "run_points"]

#: signature of a point function: (scenario dict, point, options) -> result row
PointFunction = Callable[[Mapping[str, Any], Point, PointOptions], dict[str, Any]]


def result_fields(order: int) -> list[str]:
    """Names of the numeric summaries of a point for a loop of relative degree ``order``.

    Parameters
    ----------
    order : int
        Relative degree of the plant (number of ``z<i>``, ``e<i>``).
    """
    return ([f"sup_z{i}" for i in range(order)] + [f"sup_e{i}" for i in range(order)]
            + ["sup_u", "growth_rate", "t_end"])


def _trajectory(res: Any, order: int) -> bytes:
    names = summary_outputs(order)
    buf = io.BytesIO()
    np.savez_compressed(buf, t=res.time, **{n: res[n] for n in names})
    return buf.getvalue()


def _trajectory_arrays(t: np.ndarray, Y: np.ndarray, order: int) -> bytes:
    names = summary_outputs(order)
    buf = io.BytesIO()
    np.savez_compressed(buf, t=t, **{n: Y[:, i] for i, n in enumerate(names)})
    return buf.getvalue()


def run_points(scenario: Mapping[str, Any], points: Sequence[Point],
               options: PointOptions | None = None) -> list[dict[str, Any]]:
    """Rows of :func:`run_point` for many points at once, on the batch path.

    Points with the same grid values share one scenario, one grid and one
    worker loop (:mod:`quietloop.campaign._batch`): the per-point cost is that
    of ``simulate_batch`` per plant.  The step is the scenario's ``dt`` or the
    library's default for the group's first plant; the verdict is
    :func:`quietloop.campaign._batch.stability_verdict` (the certified test
    where installed, else the envelope).

    Parameters
    ----------
    scenario : mapping
        The campaign's scenario dict.
    points : sequence of Point
    options : PointOptions, optional

    Returns
    -------
    list of dict
        One row per point, in order, with the fields of :func:`run_point`.
    """
    from ..simulation import STENCIL_NODES, StackTask, aligned_step, default_step, refuse_events
    from ._batch import judged_task

    options = PointOptions() if options is None else options
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault(json.dumps(p.grid_overrides(), sort_keys=True, default=str), []).append(i)
    rows: list[dict[str, Any] | None] = [None] * len(points)
    nan = float("nan")
    for members in groups.values():
        overrides = points[members[0]].grid_overrides()
        scn = scenario_from_dict(apply_overrides(scenario, overrides),
                                 source=f"point {points[members[0]].index}")
        refuse_events(scn)
        order = scn.plant.gamma
        valid, coords = [], []
        for i in members:
            p = points[i]
            row: dict[str, Any] = {"index": p.index, "grid_index": p.grid_index}
            row.update({name: float(v) for name, v in p.box})
            row.update(overrides)
            rows[i] = row
            try:
                if p.box:
                    scn.box.plant_at(dict(p.box))
            except ParameterError as exc:
                row.update({k: nan for k in result_fields(order)})
                row.update(status="invalid", stable=False, message=str(exc))
                continue
            valid.append(i)
            coords.append([dict(p.box)[n] for n in scn.box.names] if p.box else [scn.plant.k])
        if not valid:
            continue
        box = scn.box if points[valid[0]].box else _point_box(scn)
        pts = np.array(coords, dtype=float).reshape(len(valid), box.dimension)
        first = closed_loop_of(scn, box, pts[0])
        step = (default_step(first, scn.t_final, rtol=scn.rtol) if scn.dt is None else
                aligned_step(first.tau, scn.dt, scn.dt))
        t0, t1 = options.late_window or (scn.t_final / 2, scn.t_final)
        out = judged_task(StackTask(scn, box, pts, step, STENCIL_NODES["quintic"], (t0, t1),
                                    scn.t_final, save_every=options.save_every,
                                    keep_outputs=options.keep_trajectories), "auto")
        for j, i in enumerate(valid):
            row = rows[i]
            for k in range(order):
                row[f"sup_z{k}"] = float(out["sup_z"][j][k])
            for k in range(order):
                row[f"sup_e{k}"] = float(out["sup_e"][j][k])
            ok = out["finished"][j]
            row["sup_u"] = float(out["sup_u"][j])
            row.update(growth_rate=float(out["growth"][j]), t_end=float(out["t_end"][j]),
                       status=out["status"][j], stable=bool(out["stable"][j]),
                       message="" if ok else f"{out['status'][j]}: max |x| exceeded 1e+08 at t = "
                       f"{out['t_end'][j]:.6g} s (of {scn.t_final:g} s requested)")
            if options.keep_trajectories:
                t, Y = out["outputs"][j]
                row["trajectory"] = _trajectory_arrays(t, Y, order)
    return rows  # type: ignore[return-value]


def _point_box(scn: Any) -> Any:
    """A one-point box at the scenario's own plant, for points without box coordinates."""
    from .._model import ParameterBox

    return ParameterBox(scn.plant, {"k": (scn.plant.k, scn.plant.k)})


def closed_loop_of(scn: Any, box: Any, point: np.ndarray) -> Any:
    """The closed loop at a box point."""
    from .._model import closed_loop

    return closed_loop(box.plant_at(point), scn.law)


def run_point(scenario: Mapping[str, Any], point: Point,
              options: PointOptions | None = None) -> dict[str, Any]:
    """Simulate one point of a campaign and summarise the run.

    Parameters
    ----------
    scenario : mapping
        The campaign's scenario dict (file schema, box included).
    point : Point
        Grid values (dotted keys) and box coefficients of this point.
    options : PointOptions, optional
        Late window, ``save_every``, growth tolerance, trajectories.

    Returns
    -------
    dict
        ``index``, ``grid_index``, the box coefficients by name, the grid
        values by dotted key, ``status`` (``"ok"``, ``"diverged"``,
        ``"nonfinite"``, or ``"invalid"`` when the plant is invalid there),
        ``stable``, ``sup_z<i>``, ``sup_e<i>``, ``sup_u`` over the late window
        (NaN where the run did not reach it), ``growth_rate`` (1/s: the late
        envelope growth for a finished run, the fitted rate of the last half
        of the run for a diverged one), ``t_end``, ``message`` and, when
        asked, ``trajectory`` (``numpy.savez_compressed`` bytes of ``t``,
        ``z<i>``, ``e<i>``, ``u``).

    Notes
    -----
    ``stable`` is the spectral verdict of the point's loop
    (:func:`quietloop.analysis._certificate._stability.loop_stability`), not a property of
    the run: a slowly growing mode can hide under the forced response.  The
    run's ``growth_rate`` is reported beside it as a measurement.
    """
    options = PointOptions() if options is None else options
    overrides = point.grid_overrides()
    scn = scenario_from_dict(apply_overrides(scenario, overrides), source=f"point {point.index}")
    order = scn.plant.gamma
    row: dict[str, Any] = {"index": point.index, "grid_index": point.grid_index}
    row.update({name: float(v) for name, v in point.box})
    row.update(overrides)
    nan = float("nan")
    try:
        if point.box:
            scn = scn.with_(plant=scn.box.plant_at(dict(point.box)))
        res = scn.simulate(save_every=options.save_every)
    except ParameterError as exc:
        row.update({k: nan for k in result_fields(order)})
        row.update(status="invalid", stable=False, message=str(exc))
        return row
    t0, t1 = options.late_window or (scn.t_final / 2, scn.t_final)
    names = summary_outputs(order)
    summary = res.summary((t0, t1), names)
    stable = loop_stability(scn.loop()).stable
    row.update({f"sup_{n}": summary.sup[n] for n in names})
    row.update(growth_rate=float(summary.growth_rate), t_end=summary.t_end, status=str(summary.status),
               stable=bool(stable), message="" if res.ok else res.message)
    if options.keep_trajectories:
        row["trajectory"] = _trajectory(res, order)
    return row


def run_chunk(function: PointFunction, scenario: Mapping[str, Any] | str, points: Sequence[Point],
              options: PointOptions) -> dict[str, Any]:
    """Run ``function`` on every point of a chunk (what each executor task does).

    Parameters
    ----------
    function : callable
        :func:`run_point` or a replacement of the same signature.
    scenario : mapping or str
        The scenario dict, or its JSON.
    points : sequence of Point
    options : PointOptions

    Returns
    -------
    dict
        ``{"rows": [...], "worker": "host:pid"}``.
    """
    data = json.loads(scenario) if isinstance(scenario, str) else scenario
    if function is run_point:  # the batch path: one grid per chunk and design
        rows = run_points(data, points, options)
    else:
        rows = [function(data, p, options) for p in points]
    for row in rows:  # plain floats travel and store best
        for k, v in row.items():
            if isinstance(v, np.floating):
                row[k] = float(v)
    return {"rows": rows, "worker": f"{socket.gethostname()}:{os.getpid()}"}
