"""Tests of the signals (quietloop._model._signal_base, _signal_tones, _signal_events, _signal_sampled,
_signal_types).

References: explicit formulas written out in the tests, the matrix exponential
(``scipy.linalg.expm``) for the exosystems — closed form vs. propagation, which
agree up to round-off — exact reproduction of polynomials by interpolation,
and the FFT for the band of the random multisine.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from quietloop._errors import ParameterError, ScenarioError, ShapeError
from quietloop._model._signal_base import Constant, Exosystem, Signal, SumSignal, Zero
from quietloop._model._signal_events import Impulse, Step
from quietloop._model._signal_sampled import FunctionSignal, SampledSignal
from quietloop._model._signal_tones import BandLimitedNoise, Sinusoids
from quietloop._model._signal_types import as_signal, signal_from_dict, signal_types

T = np.linspace(0.0, 2.0, 41)


def check_exosystem(sig: Signal, t: np.ndarray, tol: float = 1e-12) -> Exosystem:
    """states @ C reproduces the signal and expm(A t) e(0) reproduces states(t).

    Both are exact up to round-off; that of expm grows like eps * |A t|, so the
    callers keep |omega t| <= ~100 rad (16 periods) for the 1e-12 tolerance.
    """
    exo = sig.exosystem()
    assert exo is not None
    E = exo.states(t)
    assert E.shape == (t.size, exo.dimension)
    np.testing.assert_allclose(E @ exo.C, sig(t), rtol=0, atol=tol)
    e0 = exo.initial_state()
    for k, tk in enumerate(t):
        np.testing.assert_allclose(expm(exo.A * tk) @ e0, E[k], rtol=0, atol=tol)
    return exo


# ----------------------------------------------------------------- Sinusoids
def test_sinusoids_formula_and_shape():
    s = Sinusoids([1.0, -0.5], [500.0, 1e3], [0.3, 1.0])
    t = np.linspace(0, 0.1, 12).reshape(3, 4)
    ref = 1.0 * np.sin(500.0 * t + 0.3) - 0.5 * np.sin(1e3 * t + 1.0)
    out = s(t)
    assert out.shape == (3, 4) and out.dtype == float
    np.testing.assert_allclose(out, ref, atol=1e-15)
    assert s(0.0).shape == () and float(s(0.0)) == pytest.approx(math.sin(0.3) - 0.5 * math.sin(1))


def test_sinusoids_default_phase_and_scalars():
    s = Sinusoids(2.0, 3.0)
    assert s.phases == (0.0,)
    np.testing.assert_allclose(s(T), 2 * np.sin(3 * T), atol=1e-15)


def test_sinusoids_exosystem_closed_form_vs_expm():
    s = Sinusoids([1.0, 0.7, -2.0], [0.5e3, 1e3, 3.0], [0.0, 1.2, -0.4])
    exo = check_exosystem(s, np.linspace(0.0, 0.1, 9))
    A = exo.A
    np.testing.assert_array_equal(A[0:2, 0:2], [[0, 500], [-500, 0]])
    np.testing.assert_array_equal(exo.C, [1.0, 0, 0.7, 0, -2.0, 0])
    np.testing.assert_allclose(exo.initial_state(), [0, 1, math.sin(1.2), math.cos(1.2),
                                                     math.sin(-0.4), math.cos(-0.4)])


def test_sinusoids_zero_frequency_is_constant():
    s = Sinusoids([2.0], [0.0], [0.5])
    np.testing.assert_allclose(s(T), 2 * math.sin(0.5))
    check_exosystem(s, T)


def test_sinusoids_frozen():
    s = Sinusoids([1.0], [2.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.amplitudes = (2.0,)  # type: ignore[misc]
    assert s == Sinusoids((1.0,), (2.0,), (0.0,)) and hash(s) == hash(Sinusoids([1], [2]))


@pytest.mark.parametrize(
    "args, exc, text",
    [
        (([1.0, 2.0], [1.0]), ShapeError, "(2, 1, 1)"),
        (([1.0], [1.0], [0.0, 1.0]), ShapeError, "(1, 1, 2)"),
        (([np.nan], [1.0]), ParameterError, "amplitudes=[nan]"),
        (([1.0], [np.inf]), ParameterError, "frequencies=[inf]"),
        (([1.0], [-2.0]), ParameterError, "frequencies=[-2.0]"),
        (([], []), ParameterError, "frequencies=[]"),
    ],
    ids=["len-amp", "len-phase", "nan-amp", "inf-freq", "negative-freq", "empty"],
)
def test_sinusoids_validation(args, exc, text):
    with pytest.raises(exc) as err:
        Sinusoids(*args)
    assert text in str(err.value) and "Fix:" in str(err.value)


# ------------------------------------------------------------ Constant, Zero
def test_constant_and_zero():
    c = Constant(2.5)
    np.testing.assert_array_equal(c(T), np.full(T.shape, 2.5))
    exo = check_exosystem(c, T)
    assert exo.dimension == 1 and exo.A.shape == (1, 1)
    z = Zero()
    np.testing.assert_array_equal(z(T), np.zeros(T.shape))
    ez = z.exosystem()
    assert ez.dimension == 0 and ez.A.shape == (0, 0) and ez.C.shape == (0,)
    assert ez.states(T).shape == (T.size, 0)


def test_constant_validation():
    with pytest.raises(ParameterError, match=r"value=nan"):
        Constant(float("nan"))
    with pytest.raises(ParameterError, match=r"value='1'"):
        Constant("1")  # type: ignore[arg-type]


# ---------------------------------------------------------------------- sums
def test_sum_signal_values_and_union_exosystem():
    a = Sinusoids([1.0], [500.0], [0.2])
    b = Sinusoids([0.5, 0.25], [1e3, 1e4])
    s = a + b + 1.5 + Zero()
    assert isinstance(s, SumSignal) and len(s.parts) == 4
    np.testing.assert_allclose(s(T), a(T) + b(T) + 1.5, atol=1e-14)
    exo = check_exosystem(s, np.linspace(0, 0.01, 6))
    assert exo.dimension == 2 + 4 + 1 + 0
    np.testing.assert_array_equal(exo.A[2:6, 2:6], b.exosystem().A)
    assert not np.any(exo.A[:2, 2:])


def test_sum_builtin_and_radd():
    a, b = Sinusoids([1.0], [2.0]), Constant(3.0)
    np.testing.assert_allclose(sum([a, b])(T), a(T) + 3.0)
    np.testing.assert_allclose((2.0 + a)(T), a(T) + 2.0)


def test_sum_without_exosystem_part():
    s = Sinusoids([1.0], [2.0]) + FunctionSignal(np.cos)
    assert s.exosystem() is None
    np.testing.assert_allclose(s(T), np.sin(2 * T) + np.cos(T))


def test_sum_rejects_non_signal():
    with pytest.raises(ParameterError, match="parts"):
        SumSignal((Zero(), "x"))  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        Zero() + "x"  # type: ignore[operator]


# --------------------------------------------------------- BandLimitedNoise
def test_band_limited_noise_deterministic_and_seeded():
    a = BandLimitedNoise(100.0, 1000.0, rms=0.3, seed=7)
    b = BandLimitedNoise(100.0, 1000.0, rms=0.3, seed=7)
    c = BandLimitedNoise(100.0, 1000.0, rms=0.3, seed=8)
    np.testing.assert_array_equal(a(T), b(T))
    assert not np.allclose(a(T), c(T))
    sin = a.as_sinusoids()
    assert isinstance(sin, Sinusoids) and len(sin.frequencies) == 64
    assert all(100.0 <= w <= 1000.0 for w in sin.frequencies)
    # the documented recipe, evaluated here by hand: frequencies then phases from
    # default_rng(seed), each term rms sqrt(2/components) sin(w t + phase)
    rng = np.random.default_rng(7)
    w = rng.uniform(100.0, 1000.0, 64)
    ph = rng.uniform(0.0, 2 * np.pi, 64)
    by_hand = 0.3 * np.sqrt(2 / 64) * np.sin(np.outer(T, w) + ph).sum(axis=1)
    # 64 terms of size 0.053 at arguments up to 1e3 * max(T): rounding of the sum ~1e-14
    np.testing.assert_allclose(a(T), by_hand, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sin(T), by_hand, rtol=0, atol=1e-12)


def test_band_limited_noise_rms_and_band():
    low, high, rms = 200.0, 800.0, 0.5
    sig = BandLimitedNoise(low, high, rms=rms, seed=3, components=32)
    dt, n = 1e-3, 2**17  # Nyquist 3142 rad/s, window 131 s
    t = np.arange(n) * dt
    x = sig(t)
    assert np.sqrt(np.mean(x**2)) == pytest.approx(rms, rel=0.03)
    X = np.fft.rfft(x * np.hanning(n))
    w = 2 * np.pi * np.fft.rfftfreq(n, dt)
    power = np.abs(X) ** 2
    margin = 4 * 2 * np.pi / (n * dt)  # a few bins of the Hann main lobe
    in_band = (w >= low - margin) & (w <= high + margin)
    assert power[in_band].sum() / power.sum() > 0.9999


def test_band_limited_noise_exosystem():
    sig = BandLimitedNoise(10.0, 50.0, rms=1.0, seed=0, components=4)
    exo = check_exosystem(sig, np.linspace(0, 1, 5))
    assert exo.dimension == 8


@pytest.mark.parametrize(
    "kwargs, text",
    [
        (dict(low=0.0, high=10.0, rms=1.0, seed=0), "low, high=(0.0, 10.0)"),
        (dict(low=10.0, high=10.0, rms=1.0, seed=0), "low, high=(10.0, 10.0)"),
        (dict(low=20.0, high=10.0, rms=1.0, seed=0), "low, high=(20.0, 10.0)"),
        (dict(low=1.0, high=10.0, rms=-1.0, seed=0), "rms=-1.0"),
        (dict(low=1.0, high=10.0, rms=1.0, seed=0, components=0), "components=0"),
        (dict(low=1.0, high=10.0, rms=1.0, seed=-1), "seed=-1"),
        (dict(low=1.0, high=np.inf, rms=1.0, seed=0), "high=inf"),
    ],
    ids=["low-zero", "low-eq-high", "low-gt-high", "rms-neg", "components-0", "seed-neg",
         "high-inf"],
)
def test_band_limited_noise_validation(kwargs, text):
    with pytest.raises(ParameterError) as err:
        BandLimitedNoise(**kwargs)
    assert text in str(err.value) and "Fix:" in str(err.value)


# ------------------------------------------------------------ FunctionSignal
def test_function_signal():
    s = FunctionSignal(lambda t: np.exp(-t))
    np.testing.assert_allclose(s(T), np.exp(-T))
    assert s.exosystem() is None
    np.testing.assert_array_equal(FunctionSignal(lambda t: 2.0)(T), np.full(T.shape, 2.0))


def scalar_only(t):
    return math.sin(t)


@pytest.mark.parametrize(
    "fn, exc, text",
    [
        (3, ParameterError, "fn=3"),
        (scalar_only, ParameterError, "scalar_only"),
        (lambda t: np.ones(3), ShapeError, "shape (3,)"),
        (lambda t: np.log(t - 0.5), ParameterError, "NaN or infinity"),
        (lambda t: t * 1j, ParameterError, "complex"),
        (lambda t: np.array(["a"] * np.size(t)), ParameterError, "not real"),
    ],
    ids=["not-callable", "scalar-only", "wrong-shape", "nan", "complex", "strings"],
)
def test_function_signal_validation(fn, exc, text):
    with np.errstate(invalid="ignore", divide="ignore"), pytest.raises(exc) as err:
        FunctionSignal(fn)
    assert text in str(err.value) and "Fix:" in str(err.value)


def test_function_signal_checks_at_evaluation():
    s = FunctionSignal(lambda t: 1.0 / (2.0 - t))
    with np.errstate(divide="ignore"), pytest.raises(ParameterError, match=r"t = \[2.0\]"):
        s(np.array([1.0, 2.0]))


# ------------------------------------------------------------- SampledSignal
def test_sampled_linear_reproduces_lines_and_cubic_reproduces_cubics():
    t = np.array([0.0, 0.3, 1.0, 1.7, 2.0])
    lin = SampledSignal(t, 2.0 * t - 1.0, kind="linear")
    np.testing.assert_allclose(lin(T), 2.0 * T - 1.0, atol=1e-14)

    def cubic(x):
        return 0.5 * x**3 - x**2 + 3.0

    cub = SampledSignal(t, cubic(t))  # not-a-knot reproduces cubics exactly
    np.testing.assert_allclose(cub(T), cubic(T), atol=1e-12)
    assert cub.exosystem() is None
    assert cub == SampledSignal(list(t), list(cubic(t))) and hash(cub) == hash(
        SampledSignal(t, cubic(t)))


def test_sampled_outside_range():
    s = SampledSignal([0.0, 1.0], [0.0, 1.0], kind="linear")
    assert float(s(1.0 + 1e-16)) == pytest.approx(1.0)  # round-off margin
    with pytest.raises(ParameterError) as err:
        s([0.5, 1.5])
    msg = str(err.value)
    assert "t=[1.5]" in msg and "[0, 1]" in msg and "not extrapolated" in msg


@pytest.mark.parametrize(
    "args, kwargs, exc, text",
    [
        (([0.0, 2.0, 1.0, 3.0], [0.0] * 4), {}, ParameterError, "not strictly increasing"),
        (([0.0, 1.0, 1.0, 3.0], [0.0] * 4), {}, ParameterError, "t[1] = 1"),
        (([0.0, 1.0, 2.0], [0.0, 1.0]), {"kind": "linear"}, ShapeError, "values="),
        (([0.0, 1.0], [0.0, np.nan]), {"kind": "linear"}, ParameterError, "values=[0.0, nan]"),
        (([0.0, 1.0, 2.0], [0.0] * 3), {}, ParameterError, "needs >= 4"),
        (([0.0], [1.0]), {"kind": "linear"}, ParameterError, "needs >= 2"),
        (([0.0, 1.0], [0.0, 1.0]), {"kind": "spline"}, ParameterError, "kind='spline'"),
    ],
    ids=["unsorted", "duplicate", "length", "nan", "cubic-few", "linear-few", "kind"],
)
def test_sampled_validation(args, kwargs, exc, text):
    with pytest.raises(exc) as err:
        SampledSignal(*args, **kwargs)
    assert text in str(err.value) and "Fix:" in str(err.value)


# ---------------------------------------------------------------- as_signal
def test_as_signal():
    s = Sinusoids([1.0], [1.0])
    assert as_signal(s) is s
    assert as_signal(None) == Zero()
    assert as_signal(2) == Constant(2.0)
    assert as_signal(np.float64(0.5)) == Constant(0.5)
    assert isinstance(as_signal(np.sin), FunctionSignal)


@pytest.mark.parametrize("bad", ["sin", [1.0, 2.0], 1 + 2j, True])
def test_as_signal_rejects(bad):
    with pytest.raises(ParameterError) as err:
        as_signal(bad)
    assert str(err.value).startswith(f"signal={bad!r}") and "Fix:" in str(err.value)


def test_evaluation_rejects_bad_times():
    with pytest.raises(ParameterError, match="NaN"):
        Zero()([0.0, np.nan])


# ----------------------------------------------------------------- describe, to_dict, registry
def test_describe_is_json_and_the_file_form_where_there_is_one():
    sigs = [
        Sinusoids([1.0], [500.0], [0.1]),
        Constant(1.0),
        Zero(),
        BandLimitedNoise(1.0, 10.0, rms=0.2, seed=4, components=3),
        FunctionSignal(np.sin),
        SampledSignal([0.0, 1.0], [1.0, 2.0], kind="linear"),
        Sinusoids([1.0], [2.0]) + Constant(3.0),
    ]
    for s in sigs:
        d = json.loads(json.dumps(s.describe()))
        assert d["type"] == (type(s).type_name or type(s).__name__)
    assert sigs[0].describe() == {"type": "sinusoids", "amplitudes": [1.0],
                                  "frequencies": [500.0], "phases": [0.1]}
    assert sigs[3].describe() == {"type": "band_limited", "low": 1.0, "high": 10.0,
                                  "rms": 0.2, "seed": 4, "components": 3}
    assert [p["type"] for p in sigs[-1].describe()["parts"]] == ["sinusoids", "constant"]


def test_every_registered_signal_round_trips_through_its_dict():
    examples = {
        "sinusoids": Sinusoids([1.0, 2.0], [500.0, 3.0], [0.1, 0.0]),
        "constant": Constant(-2.5),
        "zero": Zero(),
        "band_limited": BandLimitedNoise(1.0, 10.0, rms=0.2, seed=4, components=3),
        "sampled": SampledSignal([0.0, 0.5, 1.0], [1.0, 2.0, 0.0], kind="linear"),
        "impulse": Impulse(-1.5, time=0.25),
        "step": Step(2.0, time=1.0),
    }
    assert set(signal_types()) == set(examples)  # a new type must get an example here
    for name, sig in examples.items():
        d = json.loads(json.dumps(sig.to_dict()))
        assert d["type"] == name and signal_from_dict(d) == sig


def test_signals_without_a_file_form_and_unknown_types_say_so():
    with pytest.raises(ScenarioError, match="cannot be written"):
        FunctionSignal(np.sin).to_dict()
    with pytest.raises(ScenarioError, match="is not a known signal type"):
        signal_from_dict({"type": "chirp"})


def test_a_new_signal_type_registers_itself_and_a_taken_name_is_refused():
    from dataclasses import dataclass

    from quietloop._model import _signal_base as mod

    @dataclass(frozen=True)
    class Ramp(mod.Signal):
        type_name = "ramp_for_test"
        schema = (("slope", "number", True),)
        slope: float

        def _evaluate(self, t):
            return self.slope * t

        def to_dict(self):
            return {"type": self.type_name, "slope": self.slope}

    try:
        assert signal_from_dict({"type": "ramp_for_test", "slope": 2.0})(1.5) == 3.0
        with pytest.raises(ParameterError, match="already taken"):
            type("Other", (mod.Signal,), {"type_name": "ramp_for_test",
                                          "_evaluate": lambda self, t: t})
    finally:
        mod.SIGNAL_TYPES.remove("ramp_for_test")


# ---------------------------------------------------------------- Exosystem
def test_exosystem_validation():
    with pytest.raises(ShapeError, match="not square"):
        Exosystem(np.zeros((2, 3)), np.zeros(2), lambda t: np.zeros((t.size, 2)))
    with pytest.raises(ShapeError, match="C="):
        Exosystem(np.zeros((2, 2)), np.zeros(3), lambda t: np.zeros((t.size, 2)))
    bad = Exosystem(np.zeros((2, 2)), np.zeros(2), lambda t: np.zeros((t.size, 3)))
    with pytest.raises(ShapeError, match="state_function"):
        bad.states([0.0])


# ------------------------------------------------------------- impulse and step
@pytest.mark.parametrize("cls", [Impulse, Step])
def test_events_round_trip_and_leave_out_a_zero_time(cls):
    at_zero, later = cls(3.0), cls(-0.5, time=2.5)
    assert at_zero.to_dict() == {"type": cls.type_name, "amplitude": 3.0}
    assert later.to_dict() == {"type": cls.type_name, "amplitude": -0.5, "time": 2.5}
    for sig in (at_zero, later):
        assert signal_from_dict(json.loads(json.dumps(sig.to_dict()))) == sig
    # the scenario loader reads every key of the schema: amplitude required, time optional
    assert cls.schema == (("amplitude", "number", True), ("time", "number", False))
    assert signal_from_dict({"type": cls.type_name, "amplitude": 1}).time == 0.0


@pytest.mark.parametrize("cls", [Impulse, Step])
@pytest.mark.parametrize(("kwargs", "name"), [(dict(amplitude=float("nan")), "amplitude"),
                                              (dict(amplitude=True), "amplitude"),
                                              (dict(amplitude=1.0, time=-0.1), "time"),
                                              (dict(amplitude=1.0, time="1"), "time")])
def test_events_refuse_bad_parameters_by_name(cls, kwargs, name):
    with pytest.raises(ParameterError, match=f"^{name}="):
        cls(**kwargs)


def test_step_values_and_an_impulse_that_has_none():
    t = np.array([-1.0, 0.0, 0.999, 1.0, 3.0])
    np.testing.assert_array_equal(Step(2.0, time=1.0)(t), [0.0, 0.0, 0.0, 2.0, 2.0])
    assert Step(2.0).exosystem() is None  # 0 before its time: no generator over all t
    with pytest.raises(ParameterError, match="Dirac impulse"):
        Impulse(1.0, time=0.5)(t)  # its samples would lose it
    with pytest.raises(ParameterError, match="Dirac impulse"):
        (Impulse(1.0) + Sinusoids([1.0], [2.0]))(t)
