"""Interconnections of delay systems: :func:`interconnect` by signal name, :func:`series`
and :func:`feedback`.

Joining :class:`~quietloop._systems._systems.DelaySystem` blocks gives another one, with
the delay channels of all of them: the blocks' matrices are stacked block-diagonally, and
the algebraic loop through their direct feedthroughs is solved once (exactly, by a finite
Neumann series, when it is nilpotent).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from ._matrices import name_indices
from ._systems import DelaySystem

__all__ = ["feedback", "interconnect", "series"]

#: the matrices a block contributes, stacked block-diagonally by :func:`_stacked`
_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


def _block_diag(mats: Iterable[np.ndarray]) -> np.ndarray:
    """The matrices ``mats`` as one block-diagonal matrix (zeros elsewhere)."""
    mats = list(mats)
    rows = sum(m.shape[0] for m in mats)
    cols = sum(m.shape[1] for m in mats)
    out = np.zeros((rows, cols))
    r = c = 0
    for m in mats:
        out[r: r + m.shape[0], c: c + m.shape[1]] = m
        r += m.shape[0]
        c += m.shape[1]
    return out


def _loop_solve(N: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``(I - N)^{-1} rhs``.

    Without an algebraic loop ``N`` is nilpotent and the Neumann series
    ``I + N + N^2 + ...`` ends after at most ``len(N)`` terms: computed with
    products only, structural zeros stay exactly zero (an LU solve would leave
    round-off there, and a ~1e-16 in ``D22`` would make a retarded loop look
    neutral).  A genuine algebraic loop falls back to a linear solve.
    """
    if not N.size:
        return np.zeros((0, rhs.shape[1]))
    total = rhs.copy()
    term = rhs
    for _ in range(N.shape[0]):
        term = N @ term
        if not np.any(term):
            return total
        total = total + term
    return np.linalg.solve(np.eye(N.shape[0]) - N, rhs)


def _chop(value: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Zero the entries that are round-off of their own computation (|v| <= 1e-12 scale).

    Solving the algebraic loop leaves ~1e-16 residues where a product is
    structurally zero; for ``D22`` that would turn a retarded loop into a
    neutral one.
    """
    out = np.array(value, dtype=float)
    out[np.abs(out) <= 1e-12 * scale] = 0.0
    return out


def _equilibrated_condition(M: np.ndarray) -> float:
    """Condition number after scaling rows and columns to unit max-norm.

    Large feedthrough gains (e.g. h^-3 of a delayed difference) make a
    perfectly solvable, triangular loop look ill-conditioned; scaling first
    leaves only genuine near-singularity.
    """
    if not M.size:
        return 1.0
    r = np.max(np.abs(M), axis=1)
    if np.any(r == 0):
        return np.inf
    Ms = M / r[:, None]
    c = np.max(np.abs(Ms), axis=0)
    if np.any(c == 0):
        return np.inf
    return float(np.linalg.cond(Ms / c[None, :]))


def _unique_outputs(systems: list[DelaySystem]) -> list[str]:
    """Every block's outputs, in order, refused when a name is produced twice."""
    all_out = [o for s in systems for o in s.outputs]
    if len(set(all_out)) != len(all_out):
        dup = sorted({o for o in all_out if all_out.count(o) > 1})
        raise ParameterError(
            invalid("outputs", dup, "are produced by more than one block",
                    "rename outputs with DelaySystem.with_names so each name is produced once")
        )
    return all_out


def _external_inputs(all_in: list[str], all_out: list[str], inputs: Sequence[str] | None
                     ) -> list[str]:
    """The external inputs of the result: the unconnected inputs, in the order asked for."""
    unconnected = list(dict.fromkeys(i for i in all_in if i not in all_out))
    if inputs is None:
        return unconnected
    ext = [inputs] if isinstance(inputs, str) else list(inputs)
    bad = [e for e in ext if e not in unconnected]
    if bad:
        raise ParameterError(
            invalid("inputs", bad, f"are not unconnected inputs (those are {unconnected})",
                    "list only inputs that no block output drives")
        )
    missing = [u for u in unconnected if u not in ext]
    if missing:
        raise ParameterError(
            invalid("inputs", ext, f"leaves the unconnected input(s) {missing} undriven",
                    "add them to inputs, or add a block whose output has that name")
        )
    return ext


def _stacked(systems: list[DelaySystem]) -> dict[str, np.ndarray]:
    """The blocks side by side: block-diagonal matrices (:data:`_MATRICES`) and all delays."""
    blocks = {key: _block_diag(getattr(s, key) for s in systems) for key in _MATRICES}
    blocks["tau"] = np.concatenate([s.tau for s in systems]) if systems else np.zeros(0)
    return blocks


def _routing(all_in: list[str], all_out: list[str], ext: list[str]
             ) -> tuple[np.ndarray, np.ndarray]:
    """``E`` and ``P`` of ``u_stack = E y_stack + P r``: which output or external input
    drives each block input."""
    E = np.zeros((len(all_in), len(all_out)))
    P = np.zeros((len(all_in), len(ext)))
    for row, nm in enumerate(all_in):
        if nm in all_out:
            E[row, all_out.index(nm)] = 1.0
        else:
            P[row, ext.index(nm)] = 1.0
    return E, P


def _loop_map(blocks: dict[str, np.ndarray], E: np.ndarray, P: np.ndarray, name: str
              ) -> np.ndarray:
    """``(I - D11 E)^{-1} [C1, D11 P, D12]``: the stacked outputs from the states, the
    external inputs and the delayed signals, refused when the algebraic loop is singular."""
    D11 = blocks["D11"]
    loop = np.eye(E.shape[1]) - D11 @ E
    cond = _equilibrated_condition(loop)
    if not np.isfinite(cond) or cond > 1e12:
        raise ParameterError(
            f"interconnection {name!r} has a singular algebraic loop (I - D11 E, condition "
            f"{cond:.3g}) through direct feedthroughs. Fix: break the loop with a state or a delay."
        )
    rhs = np.hstack([blocks["C1"], D11 @ P, blocks["D12"]])
    return _loop_solve(D11 @ E, rhs)


def interconnect(
    systems: Sequence[DelaySystem],
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    name: str = "sys",
) -> DelaySystem:
    """Join systems by signal name.

    Every input of a system whose name equals an output name of some system
    (itself included) is driven by that output.  Inputs with no matching
    output are external inputs of the result; inputs of several systems that
    share a name are driven by the same external signal.

    Parameters
    ----------
    systems : sequence of DelaySystem
        The blocks.  Output names must be unique across the blocks.
    inputs : sequence of str, optional
        External inputs of the result, in this order.  Default: every
        unconnected input, in order of appearance.  Each must be unconnected.
    outputs : sequence of str, optional
        Outputs of the result, chosen among the blocks' outputs (default: all).
    name : str, optional
        Name of the result.  State names are prefixed ``"<block name>."``.

    Returns
    -------
    DelaySystem

    Raises
    ------
    ParameterError
        If output names collide, a requested name does not exist, an unconnected
        input is missing from ``inputs``, or the algebraic loop is singular.
    """
    systems = list(systems)
    if not systems:
        raise ParameterError(invalid("systems", systems, "is empty", "pass at least one system"))
    all_out = _unique_outputs(systems)
    all_in = [i for s in systems for i in s.inputs]
    ext = _external_inputs(all_in, all_out, inputs)
    b = _stacked(systems)
    E, P = _routing(all_in, all_out, ext)
    M = _loop_map(b, E, P, name)
    n, r = b["A"].shape[0], P.shape[1]
    My_x, My_r, My_v = M[:, :n], M[:, n: n + r], M[:, n + r:]
    Mu_x, Mu_r, Mu_v = E @ My_x, E @ My_r + P, E @ My_v
    out_idx = name_indices(tuple(all_out), outputs, "outputs")
    states = [f"{s.name}.{st}" for s in systems for st in s.states]
    B1, D21, D22 = b["B1"], b["D21"], b["D22"]
    return DelaySystem(
        b["A"] + B1 @ Mu_x, B1 @ Mu_r, My_x[out_idx], My_r[out_idx],
        B2=b["B2"] + B1 @ Mu_v, C2=b["C2"] + D21 @ Mu_x, D12=My_v[out_idx], D21=D21 @ Mu_r,
        D22=_chop(D22 + D21 @ Mu_v, np.abs(D22) + np.abs(D21) @ np.abs(Mu_v)),
        tau=b["tau"], inputs=ext, outputs=[all_out[i] for i in out_idx],
        states=states, name=name,
    )
def series(first: DelaySystem, second: DelaySystem, name: str | None = None) -> DelaySystem:
    """Cascade: every output of ``first`` drives the input of ``second`` at the same position.

    Parameters
    ----------
    first, second : DelaySystem
        ``first.n_outputs`` must equal ``second.n_inputs``.
    name : str, optional
        Name of the result.

    Returns
    -------
    DelaySystem
        Inputs of ``first``, outputs of ``second``.
    """
    if first.n_outputs != second.n_inputs:
        raise ShapeError(
            f"series: {first.name!r} has {first.n_outputs} output(s) but {second.name!r} has "
            f"{second.n_inputs} input(s). Fix: select matching signals first."
        )
    links = [f"_series_{i}" for i in range(first.n_outputs)]
    a = first.with_names(outputs=dict(zip(first.outputs, links, strict=True)))
    b = second.with_names(inputs=dict(zip(second.inputs, links, strict=True)))
    if b.name == a.name:
        b = b.with_names(name=b.name + "_2")
    return interconnect([a, b], inputs=list(first.inputs), outputs=list(second.outputs),
                        name=name or f"{first.name}*{second.name}")


def feedback(
    plant: DelaySystem, controller: DelaySystem, sign: float = -1.0, name: str | None = None
) -> DelaySystem:
    """Feedback loop ``u = r + sign * controller(y)``, ``y = plant(u)``.

    Parameters
    ----------
    plant : DelaySystem
        Forward path; its outputs feed ``controller``.
    controller : DelaySystem
        Feedback path; ``controller.n_inputs == plant.n_outputs`` and
        ``controller.n_outputs == plant.n_inputs``.
    sign : float, optional
        -1 (default) for negative feedback, +1 for positive.
    name : str, optional
        Name of the result.

    Returns
    -------
    DelaySystem
        Inputs ``r`` named as the plant's inputs, outputs the plant's outputs.
    """
    if controller.n_inputs != plant.n_outputs or controller.n_outputs != plant.n_inputs:
        raise ShapeError(
            f"feedback: plant {plant.name!r} is {plant.n_outputs}x{plant.n_inputs} but controller "
            f"{controller.name!r} is {controller.n_outputs}x{controller.n_inputs}. Fix: the "
            "controller must map the plant outputs to the plant inputs."
        )
    m = plant.n_inputs
    u_int = [f"_fb_u{i}" for i in range(m)]
    c_out = [f"_fb_c{i}" for i in range(m)]
    y_int = [f"_fb_y{i}" for i in range(plant.n_outputs)]
    p = plant.with_names(inputs=dict(zip(plant.inputs, u_int, strict=True)),
                         outputs=dict(zip(plant.outputs, y_int, strict=True)))
    c = controller.with_names(inputs=dict(zip(controller.inputs, y_int, strict=True)),
                              outputs=dict(zip(controller.outputs, c_out, strict=True)))
    if c.name == p.name:
        c = c.with_names(name=c.name + "_2")
    summer = DelaySystem.gain(np.hstack([np.eye(m), sign * np.eye(m)]),
                              inputs=list(plant.inputs) + c_out, outputs=u_int, name="_sum")
    loop = interconnect([p, c, summer], inputs=list(plant.inputs), outputs=y_int,
                        name=name or f"feedback({plant.name},{controller.name})")
    return loop.with_names(outputs=dict(zip(y_int, plant.outputs, strict=True)))
