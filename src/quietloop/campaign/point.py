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

from ..analysis.stability import loop_stability
from ..config import scenario_from_dict
from ..errors import ParameterError
from .spec import Point, PointOptions, apply_overrides

__all__ = ["PointFunction", "result_fields", "run_chunk", "run_point"]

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
    names = [f"z{i}" for i in range(order)] + [f"e{i}" for i in range(order)] + ["u"]
    buf = io.BytesIO()
    np.savez_compressed(buf, t=res.time, **{n: res[n] for n in names})
    return buf.getvalue()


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
    (:func:`quietloop.analysis.stability.loop_stability`), not a property of
    the run: a slowly growing mode can hide under the forced response.  The
    run's ``growth_rate`` is reported beside it as a measurement.
    ``options.growth_tol`` no longer decides anything (it is kept so that
    existing campaign files load).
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
    names = [f"z{i}" for i in range(order)] + [f"e{i}" for i in range(order)] + ["u"]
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
    rows = [function(data, p, options) for p in points]
    for row in rows:  # plain floats travel and store best
        for k, v in row.items():
            if isinstance(v, np.floating):
                row[k] = float(v)
    return {"rows": rows, "worker": f"{socket.gethostname()}:{os.getpid()}"}
