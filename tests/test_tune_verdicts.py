"""The tuner believes only proofs (issue 26): met on a proof, violated on a witness, else undecided.

The certificate's verdicts are built by hand (:class:`~quietloop.analysis.CertificateResult`)
and injected as the certifier's rigorous answer; the search itself runs on the float stand-in
of ``test_design`` (fast).  Each test fails on the tuner that read an inconclusive certificate
as "violated ... proved" (and printed "violated by inf %").
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import replace
from types import SimpleNamespace
from typing import Any

import pytest

from quietloop._scenario._scenario_file import scenario_from_dict
from quietloop.analysis import Witness
from quietloop.analysis._certificate._certificate import CertificateResult, DecayRateResult
from quietloop.tuning import Evaluation, Evaluator, tune
from quietloop.tuning._objective import Constraint
from test_design import BASE, CERT, spec_of

WITNESS = Witness(params={"q1": 1.4, "q0": 0.6}, root=0.01 + 1.2j, scale=0.9, proved=True,
                  abscissa=0.01)
STRADDLE = "the margin's bounds straddle 1"


def certificate(verdict: str, margin: tuple[float, float], *, reason: str = "",
                witness: Witness | None = None, decay: DecayRateResult | None = None,
                beta: float = 0.0) -> CertificateResult:
    """A certificate result as :func:`~quietloop.analysis.robust_stability_margin` returns it."""
    return CertificateResult(verdict=verdict, margin=margin, critical_omega=1.0, witness=witness,
                             decay_rate=decay, omega_cutoff=100.0, intervals=1, seconds=0.0,
                             method="hand-made", beta=beta, reason=reason)


class Rigged:
    """The float stand-in inside the search; ``answer(law, beta)`` for every rigorous question."""

    def __init__(self, answer: Callable[[Any, float], Any]) -> None:
        self.answer = answer

    def robust_stability_margin(self, box, law, beta=0.0, scaling="nominal", rigorous=False, **_):
        if not rigorous:
            return CERT.robust_stability_margin(box, law, beta)
        return self.answer(law, beta)


def inconclusive(law: Any, beta: float) -> CertificateResult:
    return certificate("inconclusive", (0.0, math.inf), reason=STRADDLE, beta=beta)


def strict(text_or_data: Any) -> Any:
    """Parse (or round-trip) JSON, refusing NaN and Infinity."""
    text = text_or_data if isinstance(text_or_data, str) else json.dumps(text_or_data, allow_nan=False)

    def refuse(name: str) -> None:
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def tiny():
    return scenario_from_dict(BASE)


# ------------------------------------------------------------------ one line
@pytest.mark.parametrize("cert, outcome, needle", [
    (certificate("robustly stable", (1.2, 1.3), beta=0.5), "met", ""),
    (certificate("unstable", (0.8, 0.9), witness=WITNESS, beta=0.5), "violated", "witness q1 = 1.4"),
    # "unstable" without a witness shows nothing: undecided
    (certificate("unstable", (0.8, 0.9), beta=0.5), "undecided", "names no witness"),
    (certificate("inconclusive", (0.0, math.inf), reason=STRADDLE, beta=0.5), "undecided", STRADDLE),
    # beta* >= B from a certified lower end of the decay rate: met, whatever the margin managed
    (certificate("inconclusive", (0.97, math.inf), reason=STRADDLE, beta=0.5,
                 decay=DecayRateResult(0.6, 0.7, WITNESS, True)), "met", "certified beta* >= 0.6"),
    # a decay-rate witness below B: a root right of -B
    (certificate("inconclusive", (0.0, math.inf), reason=STRADDLE, beta=0.5,
                 decay=DecayRateResult(0.2, 0.3, WITNESS, False, "no proof")), "violated", "beta* <= 0.3"),
    # an estimated lower end proves nothing, and the witness (0.7) is above B
    (certificate("inconclusive", (0.0, math.inf), reason=STRADDLE, beta=0.5,
                 decay=DecayRateResult(0.6, 0.7, WITNESS, False, "no proof")), "undecided", STRADDLE),
])
def test_the_decay_line_is_met_on_a_proof_violated_on_a_witness_else_undecided(tiny, cert, outcome,
                                                                              needle):
    ev = Evaluator(tiny, spec_of(tiny), Rigged(lambda law, beta: cert))
    line = ev.decay_constraint(tiny.law, rigorous=True)
    assert line.outcome == outcome and line.met == (outcome == "met")
    assert line.undecided == (outcome == "undecided") and line.certified == (outcome == "met")
    assert needle in line.reason
    if outcome == "met":
        assert line.violation == 0.0
    else:
        assert line.violation > 0  # the merit never rewards an unproved line


@pytest.mark.parametrize("value, proof, outcome, shown", [
    (0.45, SimpleNamespace(certified=True, upper=0.49), "met", 0.49),
    # a proved upper bound above the limit shows nothing about the gain itself
    (0.45, SimpleNamespace(certified=True, upper=0.6), "undecided", 0.45),
    (0.45, SimpleNamespace(certified=False, upper=math.inf), "undecided", 0.45),
    (0.55, SimpleNamespace(certified=False, upper=math.inf), "violated", 0.55),
])
def test_a_gain_line_is_met_only_below_a_proved_bound(tiny, value, proof, outcome, shown):
    ev = Evaluator(tiny, spec_of(tiny), CERT)
    line = ev._gain_line("|f->z0| nominal", value, 0.5, proof)
    assert line.outcome == outcome and line.value == shown
    assert line.basis == ("proved" if outcome == "met" else "estimate")
    assert (line.reason == "") == (outcome == "met")


# ------------------------------------------------------------------ the whole tune
def test_an_inconclusive_certificate_makes_the_tune_undecided_not_infeasible(tiny):
    spec = spec_of(tiny, max_evaluations=12, **{"global": False})  # one run, one candidate
    res = tune(tiny, spec, certifier=Rigged(inconclusive), workers=1, progress=False)
    assert res.status == "undecided" and res.violated == []
    assert "margin at beta = 0.5" in res.undecided
    assert "undecided" in res.tuned.description
    assert [c["status"] for c in res.candidates] == ["undecided"]
    text = res.format()
    assert text.startswith("tune tiny: UNDECIDED") and "INFEASIBLE" not in text
    assert "inf %" not in text and "VIOLATED" not in text
    line = next(ln for ln in text.splitlines() if ln.startswith("margin at beta = 0.5"))
    assert f"undecided ({STRADDLE}" in line and "proved" not in line
    assert f"undecided: margin at beta = 0.5 ({STRADDLE}" in text
    d = strict(res.to_dict())
    assert d["status"] == "undecided" and d["undecided"] == res.undecided
    margin = next(b for b in d["binding"] if b["name"] == "margin at beta = 0.5")
    assert margin["ratio"] is None and margin["outcome"] == "undecided" and STRADDLE in margin["reason"]
    row = d["tuned"]["constraints"][0]
    assert row["outcome"] == "undecided" and row["met"] is False
    assert d["table"]["tuned"]["margin"] == [0.0, None]  # no witness: null, not Infinity


def test_a_witness_makes_it_infeasible_and_no_percentage_is_infinite(tiny):
    # beta_min = 3 is out of reach: the stand-in's witness is the nominal point (m* = 0)
    spec = spec_of(tiny, constraints={"decay_rate": 3.0}, max_evaluations=12)
    res = tune(tiny, spec, certifier=CERT, workers=1, progress=False)
    assert res.status == "infeasible" and res.violated == ["margin at beta = 3"]
    text = res.format()
    assert "inf %" not in text and "VIOLATED (proved, witness q1 = 1, q0 = 1)" in text
    assert res.binding[0]["ratio"] is None
    strict(res.to_dict())


def test_a_proved_candidate_is_preferred_to_an_inconclusive_one(tiny):
    spec = spec_of(tiny, free={"alpha": [0.5, 8], "filter": {"mu": [0.01, 1.0]}},
                   constraints={"decay_rate": 3.0}, starts=2, screen=4, max_evaluations=10,
                   **{"global": False})  # the two runs the rigged answers expect
    fooled: list[Any] = []

    def answer(law, beta):
        # the first candidate checked (best float merit) gets an inconclusive certificate that
        # sits just below 1: a low merit, which once made it the answer, labelled "infeasible"
        if beta == 3.0 and law != tiny.law and not fooled:
            fooled.append(law)
            return certificate("inconclusive", (0.999, math.inf), reason=STRADDLE, beta=beta)
        return CERT.robust_stability_margin(tiny.box, law, beta)

    res = tune(tiny, spec, certifier=Rigged(answer), workers=1, progress=False)
    assert fooled and [c["status"] for c in res.candidates] == ["undecided", "infeasible"]
    assert res.status == "infeasible" and res.tuned.law != fooled[0]
    assert res.best_run == res.candidates[1]["run"]


def _evaluation(outcome: str, merit: float) -> Evaluation:
    line = Constraint("margin at beta = 0.5", 1.0, 1.0, ">=", 0.0 if outcome == "met" else 0.1,
                      verdict=outcome, reason="" if outcome == "met" else "why")
    return Evaluation(1.0, {"e1": 1.0}, (line,), merit)


def test_choose_candidate_ranks_met_then_proved_violated_then_undecided():
    from quietloop.tuning._tune import choose_candidate

    und, inf, met = _evaluation("undecided", 0.1), _evaluation("violated", 5.0), _evaluation("met", 9.0)
    assert [e.status for e in (und, inf, met)] == ["undecided", "infeasible", "met"]
    assert choose_candidate([(0, und), (1, inf), (2, met)]) == (2, met)
    assert choose_candidate([(0, und), (1, inf)]) == (1, inf)
    low = _evaluation("undecided", 0.05)
    assert choose_candidate([(0, und), (3, low)]) == (3, low)


# ------------------------------------------------------------------ command line
def _cli(tmp_path, monkeypatch, certifier: Any) -> tuple[int, dict, str]:
    import importlib

    from quietloop._scenario._scenario_file import dump_scenario_toml
    from quietloop.cli import main

    module = importlib.import_module("quietloop.tuning._tune")
    real = module.tune
    rigged = lambda *a, **k: real(*a, **{**k, "certifier": certifier, "workers": 1,  # noqa: E731
                                         "executor": None})
    monkeypatch.setattr(module, "tune", rigged)  # what the front calls
    face = importlib.import_module("quietloop.tuning")  # what the command line calls
    monkeypatch.setattr(face, "tune", rigged)
    monkeypatch.setattr(face, "certified_limits", lambda scenario, law: {})
    f = tmp_path / "tiny.toml"
    f.write_text(dump_scenario_toml(scenario_from_dict(BASE)) + """
[design]
band = [100.0, 300.0]
starts = 1
polish = 0
max_evaluations = 10

[design.free]
filter.mu = [0.01, 1.0]

[design.objective]
outputs = { e1 = 1.0 }

[design.constraints]
decay_rate = 0.5
""")
    js = tmp_path / "t.json"
    code = main(["tune", str(f), "--out", str(tmp_path), "--json", str(js), "--quiet"])
    return code, strict(js.read_text()), ""


def test_cli_exits_4_when_undecided_and_writes_strict_json(tmp_path, monkeypatch, capsys):
    code, data, _ = _cli(tmp_path, monkeypatch, Rigged(inconclusive))
    out = capsys.readouterr().out
    assert code == 4 and data["status"] == "undecided"
    assert "tune tiny: UNDECIDED" in out and "inf %" not in out


def test_cli_exits_1_when_a_witness_shows_a_violation(tmp_path, monkeypatch):
    def unstable(law, beta):
        return certificate("unstable", (0.5, 0.6), witness=WITNESS, beta=beta)

    code, data, _ = _cli(tmp_path, monkeypatch, Rigged(unstable))
    assert code == 1 and data["status"] == "infeasible"
    assert data["tuned"]["constraints"][0]["reason"].startswith("witness q1 = 1.4")


# ------------------------------------------------------------------ brackets
_BRACKET = re.compile(r"\[(-?[0-9.]+(?:e[-+]?\d+)?), (-?[0-9.]+(?:e[-+]?\d+)?)\]")


def _no_crossed_bracket(text: str) -> None:
    for lo, hi in _BRACKET.findall(text):
        assert float(lo) <= float(hi), text


@pytest.mark.parametrize("certified", [False, True])
def test_a_crossed_decay_bracket_prints_the_known_end_only(certified):
    from quietloop.tuning._verdict import bracket_text, decay_bracket_text

    row = {"decay_rate": [0.12088, 0.11683], "decay_rate_certified": certified,
           "decay_rate_reason": "the float estimate did not survive the proof"}
    text = decay_bracket_text(row)
    _no_crossed_bracket(text)
    if certified:
        assert text.startswith("beta* >= 0.12088 1/s (proved") and "0.11683" not in text
    else:
        assert text.startswith("beta* <= 0.11683 1/s (witness") and "did not survive" in text
    assert decay_bracket_text({**row, "decay_rate": [0.11683, 0.12088]}).startswith(
        "beta* in [0.11683, 0.12088] 1/s")
    assert bracket_text("m*", 1.07, math.inf) == "m* >= 1.07 (no witness)"


def test_the_tune_printout_never_shows_a_crossed_bracket(tiny):
    res = tune(tiny, spec_of(tiny, max_evaluations=10), certifier=CERT, workers=1, progress=False)
    table = {**res.table, "tuned": {**res.table["tuned"], "decay_rate": [0.12088, 0.11683],
                                    "decay_rate_certified": False, "decay_rate_reason": "estimate"}}
    text = replace(res, table=table).format()
    _no_crossed_bracket(text)
    assert "tuned: m* in [" in text and "beta* <= 0.11683 1/s (witness" in text
    assert "0.12088" not in text  # the estimate that crosses the witness is not shown as a bound


def test_strict_json_replaces_every_non_finite_number():
    import numpy as np

    from quietloop._lib._strict_json import strict_json

    data = {"a": math.inf, "b": [math.nan, 1.5, np.float64(-math.inf)],
            "c": (np.int64(3), np.bool_(True)), "d": np.array([1.0, np.inf])}
    assert strict(strict_json(data)) == {"a": None, "b": [None, 1.5, None], "c": [3, True],
                                         "d": [1.0, None]}
