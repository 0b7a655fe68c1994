"""C export: strict C99 compile, same outputs as the Python controller, CLI and bad input."""

from __future__ import annotations

import argparse
import math
import re
import shutil
from pathlib import Path

import jinja2
import jinja2.meta
import numpy as np
import pytest

from quietloop import paper
from quietloop._errors import ParameterError
from quietloop._model._control import OutputFeedback
from quietloop._scenario._scenario_file import PACKAGED_SCENARIOS
from quietloop.cli import main
from quietloop.cli._export import add_parser, cmd_export_c
from quietloop.deploy import (
    DiscreteController,
    NativeController,
    SamplePolicy,
    compile_driver,
    export_c,
    run_driver,
    validate_c_name,
)
from quietloop.deploy._codegen import _context, _environment, _render, c_sources
from quietloop.estimators import DelayedDifferences

needs_cc = pytest.mark.skipif(shutil.which("cc") is None,
                              reason="no system C compiler 'cc' on PATH: the C export cannot be "
                                     "compiled here")

N_SAMPLES = 100_000
TS = 1e-4
#: float32 bound, relative to the size of the terms of the output sum (see test_float_export)
FLOAT_BOUND = 1e-6


def _samples(n: int, seed: int = 3) -> np.ndarray:
    """Noisy samples with bursts of NaN, +-inf and out-of-range values (range [-10, 10])."""
    rng = np.random.default_rng(seed)
    t = TS * np.arange(n)
    y = np.sin(500 * t) + 0.5 * np.sin(3 * t) + 0.2 * rng.standard_normal(n)
    y[n // 5: n // 5 + 50] = np.nan
    y[3 * n // 10: 3 * n // 10 + 10] = np.inf
    y[2 * n // 5: 2 * n // 5 + 100] = -np.inf
    y[n // 2: n // 2 + 200] = 25.0
    y[::997] = np.nan  # isolated bad samples too
    return y


def _controller(row: str, **policy) -> DiscreteController:
    defaults = dict(y_min=-10.0, y_max=10.0, u_min=-1e4, u_max=1e4, max_consecutive_bad=40)
    return DiscreteController(paper.table1_scenario(row).law, TS, SamplePolicy(**{**defaults,
                                                                                  **policy}))


@pytest.fixture(scope="module")
def r5_reference():
    ctrl = _controller("proposed_r5")
    y = _samples(N_SAMPLES)
    u, flags = ctrl.run(y)
    return ctrl, y, u, flags


def _compiled(ctrl, tmp_path, precision, name="ql"):
    exp = export_c(ctrl, tmp_path / f"c_{precision}", name=name, precision=precision)
    return exp, compile_driver(exp, tmp_path / f"build_{precision}")


@needs_cc
def test_double_export_reproduces_python(r5_reference, tmp_path):
    ctrl, y, u, flags = r5_reference
    _, driver = _compiled(ctrl, tmp_path, "double")
    uc, fc, summary = run_driver(driver, y, tmp_path)
    assert np.all(np.isfinite(uc))
    # bit for bit (what docs/guide/deployment.md claims): same operations in the same order, and C99 mode
    # keeps gcc from contracting a*b + c into an FMA
    np.testing.assert_array_equal(uc, u)
    np.testing.assert_array_equal(fc, flags)
    assert summary["bad_count"] == ctrl.bad_count == int(np.sum(~np.isfinite(y) | (np.abs(y) > 10)))
    assert np.any(flags & 16)  # the long bursts raised SENSOR_FAULT
    assert summary["state_size"] >= 8 * ctrl.state_size


@needs_cc
@pytest.mark.parametrize("row, policy", [
    ("hgo", dict(on_bad="hold", out_of_range="clip")),
    ("lphgo_injected", dict(u_min=-50.0, u_max=50.0)),
    ("proposed_r2", dict(on_bad="hold", y_min=None, y_max=None)),
])
def test_double_export_other_designs(row, policy, tmp_path):
    ctrl = _controller(row, **policy)
    y = _samples(20_000, seed=5)
    u, flags = ctrl.run(y)
    _, driver = _compiled(ctrl, tmp_path, "double", name=f"c_{row}")
    uc, fc, summary = run_driver(driver, y, tmp_path)
    np.testing.assert_array_equal(uc, u)  # bit for bit, as for r = 5
    np.testing.assert_array_equal(fc, flags)
    assert summary["bad_count"] == ctrl.bad_count


@needs_cc
@pytest.mark.parametrize("row", ["proposed_r5", "hgo", "lphgo_injected", "proposed_r2"])
def test_double_export_hold_start(row, tmp_path):
    """start="hold": the first step initialises states and ring buffer from y, in C as in Python.

    The samples sit around 3 (inside the range), so the start matters: the zero start's first
    outputs differ from the hold start's by the kick of a step 0 -> 3.
    """
    law = paper.table1_scenario(row).law
    policy = SamplePolicy(y_min=-10.0, y_max=10.0, u_min=-1e4, u_max=1e4, max_consecutive_bad=40)
    ctrl = DiscreteController(law, TS, policy, start="hold")
    y = 3.0 + _samples(20_000, seed=7)
    y[0] = 3.0  # a valid first sample (the random NaNs start at index 0)
    u, flags = ctrl.run(y)
    zero, _ = DiscreteController(law, TS, policy).run(y)
    assert abs(u[0] - zero[0]) > 1.0
    exp, driver = _compiled(ctrl, tmp_path, "double", name=f"h_{row}")
    assert "started" in exp.header.read_text()
    uc, fc, summary = run_driver(driver, y, tmp_path)
    np.testing.assert_array_equal(uc, u)  # bit for bit
    np.testing.assert_array_equal(fc, flags)
    assert summary["bad_count"] == ctrl.bad_count


@needs_cc
def test_float_export(r5_reference, tmp_path):
    """float32 state: |u_f - u_d| <= 1e-6 S, S = (|D11| + |C1|_1 + |D12|_1) max|y|.

    u is a weighted sum whose weights (~1e5, from 1/h^3) cancel to alpha d_0 = 6.3, so float
    rounding of the filter state and of the terms is amplified by the size S of the terms, not
    by |u|: measured 2e-7 S (about 3 float epsilons) on these samples.
    """
    ctrl, y, u, flags = r5_reference
    _, driver = _compiled(ctrl, tmp_path, "float")
    uc, fc, summary = run_driver(driver, y, tmp_path)
    c = ctrl.coefficients
    valid = np.isfinite(y) & (np.abs(y) <= 10)
    scale = (abs(c.D11) + np.abs(c.C1).sum() + np.abs(c.D12).sum()) * np.max(np.abs(y[valid]))
    err = np.max(np.abs(uc - u))
    assert 0 < err <= FLOAT_BOUND * scale, (err, err / scale)
    np.testing.assert_array_equal(fc & 3, flags & 3)
    assert summary["bad_count"] == ctrl.bad_count
    assert summary["state_size"] < 0.6 * (8 * ctrl.state_size)


@needs_cc
def test_native_controller_steps_like_python(tmp_path):
    ctrl = _controller("lphgo_injected")
    exp = export_c(ctrl, tmp_path / "src", name="nat")
    native = NativeController(exp, tmp_path / "lib")
    y = _samples(3000, seed=9)
    u, flags = ctrl.run(y)
    out = []
    for k, yk in enumerate(y):
        out.append(native.step(yk))
        assert native.flags == flags[k]
    np.testing.assert_array_equal(out, u)
    assert native.bad_count == ctrl.bad_count and native.ts == TS
    native.reset()
    assert native.bad_count == 0 and native.step(y[0]) == u[0]


def test_generated_code_shape():
    ctrl = _controller("proposed_r5")
    header, source = c_sources(ctrl, "ql", "float")
    both = header + source
    for fn in ("void ql_init(ql_state *s)", "void ql_reset(ql_state *s)",
               "ql_real ql_step(ql_state *s, ql_real y)"):
        assert fn in both
    assert "typedef float ql_real;" in header and "#define QL_BUFFER_LEN 1500" in header
    assert not re.search(r"\b(malloc|calloc|realloc|free)\b", both)
    assert "static const ql_real QL_PHI[QL_N_STATES][QL_N_STATES]" in source
    assert re.search(r"static const ql_real QL_D12\[QL_N_DELAYS\] = \{\n    95410\.0f, -89600\.0f", source)
    assert not re.search(r"^static (?!const)[^(\n]*[=;]", source, re.M)  # no hidden mutable state
    _, dsrc = c_sources(ctrl, "ql", "double")
    assert "-33816.29999" in dsrc and "95410.0f" not in dsrc


#: NAME.h / NAME.c written by the f-string generator that the templates replaced (0.2), for
#: three designs: filter + delayed differences, the injected observer, differences without state
GOLDEN = Path(__file__).parent / "data" / "c_export"
GOLDEN_CASES = {
    "proposed_r5": (lambda: paper.table1_scenario("proposed_r5").law, 1e-4,
                    dict(y_min=-10.0, y_max=10.0, u_min=-1e4, u_max=1e4, max_consecutive_bad=40),
                    ""),
    "lphgo_injected": (lambda: paper.table1_scenario("lphgo_injected").law, 1e-3,
                       dict(y_min=-10.0, y_max=10.0, out_of_range="clip", u_min=-50.0, u_max=50.0),
                       "From scenario 'table1_lphgo_injected'"),
    "no_filter": (lambda: OutputFeedback(paper.ALPHA, paper.D, DelayedDifferences(paper.H, 4)), 1e-3,
                  dict(on_bad="hold", y_min=-10.0, u_min=0.5), ""),
}


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("case", sorted(GOLDEN_CASES))
def test_sources_match_the_stored_reference(case, precision):
    law, ts, policy, note = GOLDEN_CASES[case]
    ctrl = DiscreteController(law(), ts, SamplePolicy(**policy), warn=False)
    header, source = c_sources(ctrl, f"ql_{case}", precision, note)
    # the layout byte for byte (it is part of what the templates must keep); the coefficients,
    # which come out of a matrix exponential, to 1e-12 relative: their last digits move with the
    # numpy and scipy versions (numpy 1.26 gives another last digit on lphgo_injected)
    for got, path in ((header, GOLDEN / f"{case}_{precision}.h"),
                      (source, GOLDEN / f"{case}_{precision}.c")):
        want = path.read_text()
        # the fingerprint hashes the coefficients' bits: it moves with them
        got, want = (_FINGERPRINT.sub("fingerprint #", t) for t in (got, want))
        assert _NUMBER.sub("#", got) == _NUMBER.sub("#", want), path.name
        a = [float(x) for x in _NUMBER.findall(got)]
        b = [float(x) for x in _NUMBER.findall(want)]
        assert a == pytest.approx(b, rel=1e-12, abs=1e-300), path.name


_FINGERPRINT = re.compile(r"fingerprint(\s*\*)?\s+[0-9a-f]{16}:[0-9a-f]+")
#: a C floating literal with an exponent or a decimal point (not an identifier's digits)
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?=[fF]?\b)")


def test_a_missing_template_variable_raises():
    context = _context(_controller("lphgo_injected"), "ql", "double", "")
    header, source = _render("controller.h.j2", context), _render("controller.c.j2", context)
    assert (header, source) == c_sources(_controller("lphgo_injected"), "ql", "double")
    # printed, tested in an {% if %}, or a number of the coefficients: never silently empty
    for template, key in [("controller.h.j2", "real"), ("controller.c.j2", "injects_u"),
                          ("controller.c.j2", "has_u_max")]:
        with pytest.raises(jinja2.UndefinedError, match=f"'{key}' is undefined"):
            _render(template, {k: v for k, v in context.items() if k != key})
    numbers = {k: v for k, v in context["k"].items() if k != "gu"}
    with pytest.raises(jinja2.UndefinedError, match="'gu'"):
        _render("controller.c.j2", {**context, "k": numbers})


def test_templates_use_exactly_the_context():
    env = _environment()
    used = set()
    for template in env.list_templates():
        source = env.loader.get_source(env, template)[0]
        used |= jinja2.meta.find_undeclared_variables(env.parse(source))
    assert sorted(env.list_templates()) == ["controller.c.j2", "controller.h.j2", "step.c.j2"]
    assert used == set(_context(_controller("proposed_r5"), "ql", "float", ""))


@pytest.mark.parametrize("name", ["2ctrl", "my-ctrl", "", "int", "_ql", "a" * 22, None, "ctrl x"])
def test_bad_c_name(name, tmp_path):
    with pytest.raises(ParameterError, match=r"name=.*Fix: use"):
        validate_c_name(name)
    with pytest.raises(ParameterError, match="name="):
        export_c(_controller("hgo"), tmp_path / "out", name=name)
    assert not (tmp_path / "out").exists()


def test_bad_precision(tmp_path):
    with pytest.raises(ParameterError, match="precision='half'"):
        export_c(_controller("hgo"), tmp_path, precision="half")


def test_output_directory_rules(tmp_path):
    ctrl = _controller("hgo")
    out = tmp_path / "out"
    export_c(ctrl, out, name="ql")
    export_c(ctrl, out, name="ql")  # our own earlier output: overwritten
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ParameterError, match=r"already holds other files \(notes.txt\).*--force"):
        export_c(ctrl, out, name="ql")
    exp = export_c(ctrl, out, name="ql", force=True)
    assert (out / "notes.txt").read_text() == "mine" and exp.header.exists()
    other = tmp_path / "hand"
    other.mkdir()
    (other / "ql.c").write_text("/* hand-written */")
    with pytest.raises(ParameterError, match=r"ql\.c"):
        export_c(ctrl, other, name="ql")
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(ParameterError, match="not a directory"):
        export_c(ctrl, afile, name="ql", force=True)


# ------------------------------------------------------------------------ CLI
def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["export-c", *argv])


def test_cli_writes_the_files(tmp_path, capsys):
    # r = 5 is unstable over the box, sampled too (its corner (-1, -2, 3, 1), as in continuous
    # time): without --force nothing is written, with it the header says what was proved
    out = tmp_path / "c"
    argv = [str(PACKAGED_SCENARIOS["table1_proposed_r5"]), "--ts", "1e-3", "-o", str(out),
            "--float", "--name", "r5", "--y-range", "-10", "10", "--u-range", "-100", "100",
            "--max-bad", "20"]
    assert cmd_export_c(_args(*argv)) == 1
    assert "UNSTABLE, proved" in capsys.readouterr().err and not out.exists()
    assert cmd_export_c(_args(*argv, "--force")) == 0
    text = capsys.readouterr().out
    assert "Ts = 0.001 s (float)" in text and "zero-order hold" in text
    header = (out / "r5.h").read_text()
    assert "typedef float r5_real;" in header and "From scenario 'table1_proposed_r5'" in header
    prose = " ".join(header.replace("\n * ", " ").split())  # the comment, unwrapped
    assert "UNSTABLE, proved" in prose and "float coefficients" in prose
    assert "R5_Y_MAX = 10.0f" in (out / "r5.c").read_text()


def test_cli_errors(tmp_path, capsys):
    src = str(PACKAGED_SCENARIOS["table1_proposed_r2"])
    with pytest.raises(ParameterError, match=r"nearest valid sample time is 0\.000299401"):
        cmd_export_c(_args(src, "--ts", "3e-4", "-o", str(tmp_path / "a")))
    assert main(["export-c", src, "--ts", "0", "-o", str(tmp_path / "b")]) == 2
    assert "ts=0.0: must be a finite sample time > 0 s" in capsys.readouterr().err
    assert main(["export-c", src, "--ts", "1e-3", "-o", str(tmp_path / "c"),
                 "--name", "bad-name"]) == 2
    assert "is not a valid C identifier" in capsys.readouterr().err
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "keep.me").write_text("")
    assert main(["export-c", src, "--ts", "1e-3", "-o", str(tmp_path / "d")]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["export-c", src, "--ts", "1e-3", "-o", str(tmp_path / "d"), "--force"]) == 0
    header = (tmp_path / "d" / "quietloop_ctrl.h").read_text()
    prose = " ".join(header.replace("\n * ", " ").split())  # the comment, unwrapped
    assert "over every plant of the box: robustly stable, proved" in prose


def test_cli_refuses_a_loop_proved_unstable(tmp_path, capsys):
    argv = ["export-c", str(PACKAGED_SCENARIOS["table1_hgo"]), "--ts", "0.05", "-o",
            str(tmp_path / "hgo")]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 1 and "UNSTABLE, proved" in err and "Nothing was written" in err
    assert not (tmp_path / "hgo").exists()
    code = main([*argv, "--force"])
    err = capsys.readouterr().err
    assert code == 0 and "warning: the sampled closed loop is unstable at ts=0.05 s" in err
    assert re.search(r"rightmost discrete pole is z = \S+ \(\|z\| = 1\.3\d*", err)
    assert math.isfinite(float(re.search(r"\|z\| = ([0-9.]+)", err).group(1)))
