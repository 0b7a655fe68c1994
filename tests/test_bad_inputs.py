"""Property test: bad values given to the public constructors, ``simulate`` and the other entry
points raise a :class:`QuietloopError` subclass, never a raw Python exception from deep inside.

One argument at a time is replaced by a value drawn from a list of typical mistakes (NaN, inf,
bool, None, empty, wrong length, negative, zero, huge, tiny, a string); every other argument stays
valid.  Three outcomes are told apart:

* a ``QuietloopError``: what we want;
* any other exception (``MemoryError``, ``ZeroDivisionError``, ``IndexError``, ``TypeError``,
  ``ValueError``, ...): a failure;
* no exception: allowed only where the value is a legal one for that argument (a negative
  amplitude, a huge horizon that the memory guard accepts, ...); values that are never legal
  numbers (NaN, bools, strings; None where the argument is not optional) must be refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quietloop import DelaySystem, ParameterError, QuietloopError
from quietloop._model._control import OutputFeedback, closed_loop
from quietloop._model._filters import LowPassCascade
from quietloop._model._plant import Plant
from quietloop._model._signal_base import Constant
from quietloop._model._signal_sampled import SampledSignal
from quietloop._model._signal_tones import BandLimitedNoise, Sinusoids
from quietloop._model._uncertainty import ParameterBox
from quietloop.analysis._frequency._frequency import frequency_response
from quietloop.deploy import DiscreteController, SamplePolicy
from quietloop.estimators import DelayedDifferences, HighGainObserver, LowPowerHighGainObserver
from quietloop.simulation import simulate

NAN, INF = math.nan, math.inf

# a bad step is replaced with a warning, a huge value may overflow on the way to its refusal:
# neither is what this module tests
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::RuntimeWarning")

#: Values that are never a legal number: each must be refused wherever a number is expected.
NEVER_NUMBERS = [NAN, INF, -INF, True, False, np.bool_(True), "x", [NAN], [True, 1.0], [INF]]
#: Values that are legal for some arguments and not for others.
MAYBE = [None, [], (), -1.0, 0.0, 1e300, -1e300, 1e-300, 1e-9, 1e-6, [1.0] * 7, [[1.0, 2.0]], 7]
BAD_VALUES = NEVER_NUMBERS + MAYBE


def _law(h: float = 0.05) -> OutputFeedback:
    return OutputFeedback(alpha=7, d=(0.9, 1.5, 2.0, 0.5),
                          estimator=DelayedDifferences(h=h, order=4),
                          filter=LowPassCascade(r=2, mu=0.01, sigma=(1.0, 1.0)))


PLANT = Plant(Q=(1, 0.1, 2, 3, 1))
LOOP = closed_loop(PLANT, _law())
SMALL = DelaySystem([[-1.0]], [[1.0]], [[1.0]], B2=[[0.5]], C2=[[1.0]], tau=[0.1],
                    inputs=["u"], outputs=["x"])


def _controller_step(y):
    ctrl = DiscreteController(_law(), 1e-3, warn=False)
    return ctrl.step(y)


def _estimator_loop(h, order):
    """The estimator is only useful inside a loop: build that too (it is where h = 1e-120 broke)."""
    est = DelayedDifferences(h=h, order=order)
    law = OutputFeedback(alpha=7, d=(0.9, 1.5, 2.0, 0.5)[:est.order] or (1.0,), estimator=est)
    return closed_loop(Plant(Q=(1,) + (1.0,) * est.order), law)


#: name -> (callable, valid keyword arguments, arguments for which None is legal,
#:          {argument: values that are legal for it although in NEVER_NUMBERS})
CASES = {
    "Plant": (Plant, dict(Q=(1, 0.1, 2, 3, 1), R=(1.0,), k=1.0), set(), {}),
    "ParameterBox": (lambda plant, q0, q1: ParameterBox(plant, {"q0": q0, "q1": q1}),
                     dict(plant=PLANT, q0=(-1.0, 1.0), q1=(-3.0, 3.0)), set(), {}),
    "Sinusoids": (Sinusoids, dict(amplitudes=[1.0, 1.0], frequencies=[500.0, 1e3],
                                  phases=[0.0, 0.5]), {"phases"}, {}),
    "Constant": (Constant, dict(value=1.0), set(), {}),
    "BandLimitedNoise": (BandLimitedNoise, dict(low=100.0, high=200.0, rms=0.1, seed=0,
                                                components=8), set(), {}),
    "SampledSignal": (SampledSignal, dict(t=[0.0, 0.1, 0.2, 0.3], values=[0.0, 1.0, 0.0, 1.0]),
                      set(), {}),
    "LowPassCascade": (LowPassCascade, dict(r=2, mu=0.01, sigma=(1.0, 1.0)), set(), {}),
    "DelayedDifferences": (_estimator_loop, dict(h=0.05, order=4), set(), {}),
    "HighGainObserver": (HighGainObserver, dict(ell=10.0, coefficients=(4, 6, 4, 1), order=4),
                         {"coefficients"}, {}),
    "HighGainObserver(order)": (HighGainObserver, dict(ell=10.0, order=3), set(), {}),
    "LowPowerHighGainObserver": (LowPowerHighGainObserver, dict(ell=10.0, order=4, k=1.0),
                                 set(), {}),
    "OutputFeedback": (OutputFeedback, dict(alpha=7.0, d=(0.9, 1.5, 2.0, 0.5),
                                            estimator=DelayedDifferences(h=0.05, order=4),
                                            filter=None), {"filter"}, {}),
    "DelaySystem": (lambda A, B1, C1, tau: DelaySystem(A, B1, C1, B2=[[0.5]], C2=[[1.0]], tau=tau),
                    dict(A=[[-1.0]], B1=[[1.0]], C1=[[1.0]], tau=[0.1]), {"B1", "C1"}, {}),
    "SamplePolicy": (SamplePolicy, dict(y_min=-10.0, y_max=10.0, u_min=-1e3, u_max=1e3,
                                        max_consecutive_bad=5),
                     {"max_consecutive_bad", "y_min", "y_max", "u_min", "u_max"},
                     {"y_min": [-INF], "u_min": [-INF], "y_max": [INF], "u_max": [INF]}),
    "DiscreteController": (lambda law, ts: DiscreteController(law, ts, warn=False),
                           dict(law=_law(), ts=1e-3), set(), {}),
    "DiscreteController.step": (_controller_step, dict(y=0.5), set(),
                                # the sample policy decides what to do with bad samples
                                {"y": [NAN, INF, -INF]}),
    "simulate": (lambda t_final, x0, history, dt, save_every, threshold: simulate(
        SMALL, t_final, inputs={"u": 1.0}, x0=x0, history=history, dt=dt, save_every=save_every,
        threshold=threshold),
        dict(t_final=1.0, x0=[0.5], history=0.0, dt=None, save_every=1, threshold=1e8),
        {"x0", "history", "dt"}, {"threshold": [INF]}),
    "simulate(loop)": (lambda t_final, dt: simulate(LOOP, t_final, dt=dt),
                       dict(t_final=0.2, dt=None), {"dt"}, {}),
    "frequency_response": (lambda omega: frequency_response(LOOP, omega, "w", "e0"),
                           dict(omega=[500.0]), set(), {}),
}

ARGS = [(case, arg) for case, (_, base, _, _) in CASES.items() for arg in base]


def _must_refuse(case: str, arg: str, value) -> bool:
    _, _, optional, legal = CASES[case]
    if value is None:
        return arg not in optional
    if any(value is v or (isinstance(v, float) and isinstance(value, float) and v == value)
           for v in legal.get(arg, [])):
        return False
    if isinstance(value, list) and any(isinstance(v, float) and math.isinf(v) for v in value):
        return not any(isinstance(v, list) for v in legal.get(arg, []))
    return any(value is v for v in NEVER_NUMBERS)


def _attempt(case: str, arg: str, value) -> str | None:
    """None if the outcome is acceptable, else what went wrong."""
    fn, base, _, _ = CASES[case]
    try:
        fn(**{**base, arg: value})
    except QuietloopError:
        return None
    except Exception as exc:  # any other exception is exactly the failure
        return f"{case}({arg}={value!r}) raised {type(exc).__name__}: {exc}"
    if _must_refuse(case, arg, value):
        return f"{case}({arg}={value!r}) was accepted"
    return None


@pytest.mark.parametrize(("case", "arg"), [("DelayedDifferences", "h"), ("simulate", "t_final"),
                                           ("simulate", "dt"), ("Plant", "Q")])
def test_every_listed_bad_value_of_the_issue(case, arg):
    """The values the audit found crashing, each tried explicitly (not left to chance)."""
    problems = [p for v in [*BAD_VALUES, 1e-100, 1e-120, 1e-12]
                if (p := _attempt(case, arg, v)) is not None]
    assert not problems, "\n".join(problems)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(ARGS), st.sampled_from(BAD_VALUES))
def test_bad_values_raise_quietloop_errors(case_arg, value):
    case, arg = case_arg
    problem = _attempt(case, arg, value)
    assert problem is None, problem


def test_the_base_arguments_are_valid():
    """Each case succeeds with its base arguments, so a refusal above is due to the bad value."""
    for fn, base, _, _ in CASES.values():
        fn(**base)


# ------------------------------------------------ the inputs the audit named, message by message
@pytest.mark.parametrize("h", [1e-120, 1e-100, 1e-6])
def test_delayed_differences_refuses_an_h_without_precision(h):
    """1e-120 raised a raw ZeroDivisionError, 1e-100 a misleading 'singular algebraic loop'."""
    with pytest.raises(ParameterError) as exc:
        DelayedDifferences(h=h, order=4)
    msg = str(exc.value)
    assert msg.startswith(f"h={h!r}:") and "no correct digit" in msg and "h >= 1.21e-05" in msg
    DelayedDifferences(h=1.3e-5, order=4)  # just above the bound 2 eps^(1/3): accepted
    DelayedDifferences(h=1e-120, order=1)  # no difference at all: any h is fine


@pytest.mark.parametrize(("call", "shown"), [
    (lambda: frequency_response(LOOP, [True], "w", "e0"), "omega=[True]"),
    (lambda: _controller_step(True), "y=True"),
    (lambda: DelayedDifferences(h=True, order=4), "h=True"),
    (lambda: simulate(SMALL, True, inputs={"u": 1.0}), "t_final=True"),
    (lambda: Plant(Q=(1, 0.1, 2, 3, 1), k=np.True_), f"k={np.True_!r}"),
])
def test_bools_are_not_taken_for_numbers(call, shown):
    """frequency_response(loop, [True]) ran at 1 rad/s and step(True) read y = 1.0."""
    with pytest.raises(ParameterError, match=r"bool|not a number") as exc:
        call()
    assert str(exc.value).startswith(shown), str(exc.value)


def test_messages_show_the_value_as_given():
    with pytest.raises(ParameterError) as exc:
        Plant(Q=None)
    assert str(exc.value).startswith("Q=None:") and "nan" not in str(exc.value)
    with pytest.raises(ParameterError) as exc:  # was reported as the loop's internal D11
        OutputFeedback(alpha=7, d=(1e307, 3e307, 3e307, 1e307),
                       estimator=DelayedDifferences(h=0.05, order=4))
    assert str(exc.value).startswith("d=(1e+307, 3e+307, 3e+307, 1e+307):")
    assert "D11" not in str(exc.value) and "overflow" in str(exc.value)
    with pytest.raises(ParameterError) as exc:  # was printed reversed, as D's coefficients
        OutputFeedback(alpha=7, d=(0.9, -1.5, 2, 0.5), estimator=DelayedDifferences(h=0.05, order=4))
    assert str(exc.value).startswith("d=(0.9, -1.5, 2, 0.5):") and "not Hurwitz" in str(exc.value)
