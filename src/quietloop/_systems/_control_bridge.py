"""The bridge to python-control: a delay-free system to and from ``StateSpace`` and
``TransferFunction``.

:class:`~quietloop._systems._systems.DelaySystem`'s ``to_statespace``,
``to_transfer_function`` and ``from_control`` go through these functions, which see its
matrices and names only (python-control is imported on first use).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._errors import DelayStructureError, ParameterError, invalid

__all__ = ["control_statespace", "control_transfer_function", "lti_arguments"]


def control_statespace(A: np.ndarray, B1: np.ndarray, C1: np.ndarray, D11: np.ndarray, *,
                       tau: np.ndarray, inputs: Sequence[str], outputs: Sequence[str],
                       states: Sequence[str], name: str) -> Any:
    """A python-control ``StateSpace`` of a delay-free system.

    Parameters
    ----------
    A, B1, C1, D11 : numpy.ndarray
        The system's matrices of the external signals.
    tau : numpy.ndarray
        Its delays (none for a system that converts).
    inputs, outputs, states : sequence of str
        Its signal names.
    name : str
        Its name.

    Returns
    -------
    control.StateSpace

    Raises
    ------
    DelayStructureError
        If the system has delay channels (they would be dropped).
    """
    import control

    if tau.size:
        raise DelayStructureError(
            f"system {name!r} has {tau.size} delay channel(s) {tau.tolist()} "
            "s; converting it to a StateSpace would drop them. Fix: keep it as a "
            "DelaySystem, or approximate the delays explicitly (e.g. control.pade) first."
        )
    return control.ss(
        np.array(A), np.array(B1), np.array(C1), np.array(D11),
        inputs=list(inputs), outputs=list(outputs), states=list(states),
        name=name,
    )


def control_transfer_function(statespace: Any) -> Any:
    """The python-control ``TransferFunction`` of a ``StateSpace``.

    Parameters
    ----------
    statespace : control.StateSpace
        From :func:`control_statespace`.

    Returns
    -------
    control.TransferFunction
    """
    import control

    return control.ss2tf(statespace)


def lti_arguments(sys: Any, name: str | None = None) -> dict[str, Any]:
    """The ``DelaySystem`` arguments of a python-control ``StateSpace`` or ``TransferFunction``.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        A continuous-time LTI system.
    name : str, optional
        Name of the result (default: the system's own name).

    Returns
    -------
    dict
        ``A``, ``B1``, ``C1``, ``D11``, ``name``, ``states``, ``inputs`` and ``outputs``.

    Raises
    ------
    ParameterError
        If ``sys`` is discrete-time or not a python-control LTI system.
    """
    import control

    if isinstance(sys, control.TransferFunction):
        ss = control.tf2ss(sys)
        ss_names = dict(inputs=list(sys.input_labels), outputs=list(sys.output_labels))
    elif isinstance(sys, control.StateSpace):
        ss = sys
        ss_names = dict(inputs=list(sys.input_labels), outputs=list(sys.output_labels),
                        states=list(sys.state_labels))
    else:
        raise ParameterError(
            invalid("sys", type(sys).__name__, "is not a python-control StateSpace or "
                    "TransferFunction", "pass control.ss(...) or control.tf(...)")
        )
    if ss.dt not in (0, None):
        raise ParameterError(
            invalid("sys.dt", ss.dt, "is a discrete-time system", "pass a continuous one")
        )
    return dict(
        A=ss.A, B1=ss.B, C1=ss.C, D11=ss.D, name=name or sys.name,
        states=ss_names.get("states", [f"x{i}" for i in range(ss.nstates)]),
        inputs=ss_names["inputs"], outputs=ss_names["outputs"],
    )
