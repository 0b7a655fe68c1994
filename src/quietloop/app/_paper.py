"""Section 5 of the paper as data: the example plant, the box Xi, Table 1 and Fig. 1.

Every number here is copied from the paper as printed (Furtat & Nekhoroshikh,
Section 5, eqs. (40)-(44), Table 1 and the text around Fig. 1).  Nothing is
computed here; :mod:`quietloop.app._reproduce` computes our values and sets them
beside these.
"""

from __future__ import annotations

from .._model import LowPassCascade, OutputFeedback, ParameterBox, Plant, Sinusoids, Zero
from .._scenario import Scenario
from ..estimators import (
    PAPER_HGO_COEFFICIENTS,
    PAPER_HGO_ELL,
    PAPER_LPHGO_ELL,
    PAPER_LPHGO_GAINS,
    DelayedDifferences,
    HighGainObserver,
    LowPowerHighGainObserver,
)

__all__ = [
    "ALPHA",
    "BOX_INTERVALS",
    "FIG1_ERROR_BOUND",
    "FIG1_SIGNAL_BOUND",
    "FIG1_SIGNAL_BOUND_FROM",
    "MU",
    "SIGMA",
    "TABLE1_PRINTED",
    "TABLE1_ROWS",
    "TABLE1_WINDOW_START",
    "Z0",
    "D",
    "H",
    "box",
    "fig1_scenario",
    "table1_scenario",
    "table1_scenarios",
]

#: the set Xi below (40)
BOX_INTERVALS = {"q3": (-1.0, 0.1), "q2": (-2.0, 2.0), "q1": (-3.0, 3.0), "q0": (-1.0, 1.0)}
#: control law (41)
ALPHA = 7.0
D = (0.9, 1.5, 2.0, 0.5)
#: observer (42)
H = 1.0 / 20.0
#: filter (3) as chosen in Section 5
MU = 0.01
SIGMA = 1.0
#: z(0) = 1, z'(0) = z''(0) = 0, z'''(0) = -1
Z0 = (1.0, 0.0, 0.0, -1.0)

#: Table 1 of the paper, e^(0..3), "at steady-state mode (after 8 s)"; None where not printed
TABLE1_PRINTED: dict[str, tuple[float, float, float, float] | None] = {
    "hgo": (0.22, 8.41, 132.3, 698.0),
    "lphgo": (0.26, 4.9, 31.1, 266.1),
    "lphgo_injected": None,
    "proposed_r2": (0.04, 0.2, 2.0, 57.0),
    "proposed_r5": (3e-3, 7.5e-4, 2e-3, 5e-3),
}
#: row order and labels
TABLE1_ROWS: dict[str, str] = {
    "hgo": "(41), (43) high-gain observer",
    "lphgo": "(41), (44) modified high-gain observer, as printed",
    "lphgo_injected": "(41), (44) with the input k u injected (not in the paper)",
    "proposed_r2": "proposed (3), (41), (42), r = 2",
    "proposed_r5": "proposed (3), (41), (42), r = 5",
}
TABLE1_WINDOW_START = 8.0
#: Fig. 1 claims: ``|z^(i)| <= 0.014`` after 10 s and ``|e^(i)| <= 2e-3`` after 10 s
FIG1_SIGNAL_BOUND = 0.014
FIG1_ERROR_BOUND = 2e-3
FIG1_SIGNAL_BOUND_FROM = 10.0


def box(plant: Plant | None = None) -> ParameterBox:
    """The uncertainty set Xi of Section 5 around ``plant`` (default: Table 1's plant)."""
    return ParameterBox(plant or _table1_plant(), BOX_INTERVALS)


def _table1_plant() -> Plant:
    return Plant(Q=(1.0, 0.0, 1.0, 1.0, 0.0))  # q3 = 0, q2 = 1, q1 = 1, q0 = 0


def _law(row: str) -> OutputFeedback:
    if row == "hgo":
        est = HighGainObserver(ell=PAPER_HGO_ELL, coefficients=PAPER_HGO_COEFFICIENTS)
        return OutputFeedback(ALPHA, D, est)
    if row in ("lphgo", "lphgo_injected"):
        est = LowPowerHighGainObserver(ell=PAPER_LPHGO_ELL, gains=PAPER_LPHGO_GAINS,
                                       inject_input=row == "lphgo_injected", k=1.0)
        return OutputFeedback(ALPHA, D, est)
    r = {"proposed_r2": 2, "proposed_r5": 5}[row]
    return OutputFeedback(ALPHA, D, DelayedDifferences(H, 4), LowPassCascade(r, MU, SIGMA))


def table1_scenario(row: str, t_final: float = 20.0) -> Scenario:
    """One row of Table 1: q = (0, 1, 1, 0), f = 0, w = sin(500 t).

    Parameters
    ----------
    row : str
        One of :data:`TABLE1_ROWS`.
    t_final : float
        Horizon in seconds.

    Returns
    -------
    Scenario
    """
    if row not in TABLE1_ROWS:
        from .._errors import ParameterError, invalid

        raise ParameterError(invalid("row", row, "is not a Table 1 row", f"use {list(TABLE1_ROWS)}"))
    plant = _table1_plant()
    return Scenario(
        name=f"table1_{row}", plant=plant, law=_law(row), w=Sinusoids([1.0], [500.0]), f=Zero(),
        z0=Z0, t_final=t_final, box=box(plant), description=f"Table 1: {TABLE1_ROWS[row]}",
    )


def table1_scenarios(t_final: float = 20.0) -> dict[str, Scenario]:
    """Every row of Table 1 (plus the injected variant of (44))."""
    return {row: table1_scenario(row, t_final) for row in TABLE1_ROWS}


def fig1_scenario(t_final: float = 20.0) -> Scenario:
    """Fig. 1: q = (0.1, 2, 3, 1), f = sin t, w = sin 500t + sin 1000t + sin 1e4 t, r = 5."""
    plant = Plant(Q=(1.0, 0.1, 2.0, 3.0, 1.0))
    return Scenario(
        name="fig1", plant=plant, law=_law("proposed_r5"),
        w=Sinusoids([1.0, 1.0, 1.0], [500.0, 1000.0, 1e4]), f=Sinusoids([1.0], [1.0]),
        z0=Z0, t_final=t_final, box=box(plant),
        description="Fig. 1: proposed (3), (41), (42) with r = 5 at the box vertex q = (0.1, 2, 3, 1)",
    )
