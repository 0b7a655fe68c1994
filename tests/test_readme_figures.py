"""The figures of the README and the user guide, read from their text and computed again, at the
digits they print.

Every figure is taken from its table cell (or sentence) of README.md or of a page of the user
guide (docs/guide/*.md), read as one text, so an edit of the docs is checked as well as an edit
of the code.  Each table and passage is printed in one place only (the reader refuses one it
finds twice): the README shows the reproduction and the certificates of the paper's designs, the
guide pages the rest.  A figure agrees when the computed value lies within
half a unit of its last printed digit ("0.2179": 5e-5; "3162": 0.5; "4,400": 50).  Where half a
unit is more than 0.49 % of the figure, a value 1 % off could still round to it: such a figure
is also checked against a second computation (a dense scan of the exact frequency response, a
closed form, the exact steady-state amplitude) to a tolerance that a 1 % error exceeds by far,
and :func:`check` refuses a coarse figure without one.

What is computed once per module (the expensive part; the module takes 35-55 s on 2 shared
cores): the rigorous certificates of the five paper designs (margin and decay rate, ~7-13 s),
the certified h and mu margins of r = 2 and r = 5, with their proved intervals (~9-17 s), and of
the tuned design (~7 s), the tuned design's certificates (~4 s), and the certified verdict of the
10,000 plants of the batch (~3-4 s; simulating all of them would cost 20 s more, see its fixture).
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from quietloop import paper
from quietloop._model._control import closed_loop
from quietloop._scenario._scenario_file import packaged_scenario
from quietloop.analysis._certificate._certificate import point_stability, robust_stability_margin
from quietloop.analysis._certificate._certified_margins import certified_margin
from quietloop.analysis._characteristic._roots import spectral_abscissa
from quietloop.analysis._frequency._band import worst_case_band
from quietloop.app._reproduce import STEADY, STEADY_STOP, WINDOW
from quietloop.tuning import load_design

ROOT = Path(__file__).resolve().parents[1]
#: where the figures are printed: the README and the pages of the user guide
SOURCES = [ROOT / "README.md", *sorted((ROOT / "docs" / "guide").glob("*.md"))]
#: one text; the blank lines keep a table at the end of one file from running into the next
TEXT = "\n\n".join(path.read_text(encoding="utf-8") for path in SOURCES)
FRONT_PAGE = SOURCES[0].read_text(encoding="utf-8")
TUNED_TOML = ROOT / "src/quietloop/scenarios/tune_paper_tuned.toml"

#: a printed figure whose half unit is above this fraction of it cannot catch a 1 % error alone
COARSE = 0.0049

#: the band of the printed band-worst gains, rad/s
BAND = (400.0, 600.0)
OUTPUTS = ["e0", "e1", "e2", "e3", "u"]


# ------------------------------------------------------------------ reading the docs
def table(header: str) -> dict[str, list[str]]:
    """The table whose header line starts with ``header``: first cell -> other cells."""
    lines = TEXT.splitlines()
    at = [i for i, line in enumerate(lines) if line.startswith(header)]
    assert len(at) == 1, f"docs: {len(at)} tables start with {header!r}; this test reads one"
    rows: dict[str, list[str]] = {}
    for line in lines[at[0] + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        rows[cells[0]] = cells[1:]
    return rows


def cell(rows: dict[str, list[str]], row: str, column: int) -> str:
    assert row in rows, f"docs: no row {row!r} in the table (rows: {list(rows)})"
    return rows[row][column]


NUMBER = re.compile(r"[-−]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:e[-−+]?\d+)?")


def figures(text: str) -> list[str]:
    """The numbers of ``text`` as printed ("−0.0691", "4,400", "1.5e-7")."""
    return NUMBER.findall(text)


def sentence(pattern: str) -> tuple[str, ...]:
    """The groups of the one passage of the docs matching ``pattern`` (whitespace-insensitive)."""
    found = re.findall(pattern.replace(" ", r"\s+"), TEXT)
    assert len(found) == 1, f"docs: {len(found)} passages match {pattern!r}; this test reads one"
    return found[0] if isinstance(found[0], tuple) else (found[0],)


def printed(token: str) -> tuple[float, float]:
    """(value, half a unit of the last printed digit); trailing zeros of an integer are not
    digits ("4,400" has two)."""
    text = token.replace("−", "-").replace(",", "")
    mantissa, _, exponent = text.partition("e")
    if "." in mantissa:
        last = -len(mantissa.split(".")[1])
    else:
        digits = mantissa.lstrip("-")
        last = len(digits) - len(digits.rstrip("0")) if digits.strip("0") else 0
    return float(text), 0.5 * 10.0 ** (last + (int(exponent) if exponent else 0))


def check(what: str, value: float, token: str, *, second: float | None = None,
          rel: float | None = None) -> None:
    """``value`` (what the code gives) agrees with the printed ``token`` at its digits.

    ``second`` is an independent computation of the same number, compared with ``value`` to
    ``rel``; a figure printed coarser than ``COARSE`` needs one."""
    p, half = printed(token)
    if second is not None:
        assert value == pytest.approx(second, rel=rel), f"{what}: {value!r} against {second!r}"
    else:
        assert half <= COARSE * abs(p), (
            f"{what} = {token} is printed too coarsely to catch a 1 % error on its own: "
            "give a second computation")
    agrees = abs(value - p) <= half * (1 + 1e-9)
    assert agrees, f"{what}: the docs print {token}, the code gives {value:.8g}"


def bracket(what: str, lo: float, hi: float, text: str) -> None:
    """A printed bracket "[lo, hi]" against certified lower and upper bounds."""
    tokens = figures(text)[:2]
    assert len(tokens) == 2, f"{what}: no bracket in {text!r}"
    check(f"{what}, lower", lo, tokens[0])
    check(f"{what}, upper", hi, tokens[1])


def verdict_of(text: str) -> str:
    """"**robustly stable (proof)**" -> "robustly stable (proof)"."""
    return text.replace("*", "").strip()


# ------------------------------------------------------------------ computed once
DESIGNS = ["proposed_r2", "proposed_r5", "hgo", "lphgo", "lphgo_injected"]


@pytest.fixture(scope="module")
def scenarios():
    return {row: paper.table1_scenario(row) for row in DESIGNS}


@pytest.fixture(scope="module")
def certificates(scenarios):
    """What `make analyze` computes: margin and decay rate, rigorous, with the witness's roots."""
    return {row: robust_stability_margin(s.box, s.law) for row, s in scenarios.items()}


@pytest.fixture(scope="module")
def margins(scenarios):
    return {(row, p): certified_margin(scenarios[row].box, scenarios[row].law, p)
            for row in ("proposed_r2", "proposed_r5") for p in ("h", "mu")}


def _scan(loop, outputs):
    """max over a grid of 0.01 rad/s of |H_{w->o}(j omega)|, and where: a second worst case."""
    omega = np.linspace(*BAND, 20001)
    gain = np.abs(loop.select(inputs=["w"], outputs=outputs).transfer_matrix(omega)[:, :, 0])
    return ({o: float(g) for o, g in zip(outputs, gain.max(axis=0), strict=True)},
            {o: float(omega[k]) for o, k in zip(outputs, gain.argmax(axis=0), strict=True)})


@pytest.fixture(scope="module")
def band(scenarios):
    """Band-worst gains at the nominal plant (worst_case_band) and a dense scan beside them."""
    out = {}
    for row in ("proposed_r2", "proposed_r5", "hgo", "lphgo_injected"):
        loop = scenarios[row].loop()
        wc = worst_case_band(loop, BAND, "w", OUTPUTS)
        h500 = np.abs(loop.select(inputs=["w"], outputs=OUTPUTS).transfer_matrix([500.0])[0, :, 0])
        out[row] = (wc, _scan(loop, OUTPUTS), dict(zip(OUTPUTS, h500, strict=True)))
    return out


@pytest.fixture(scope="module")
def table1_runs():
    """Table 1's runs as `quietloop reproduce` makes them: 40 s at the default step."""
    return {row: paper.table1_scenario(row, t_final=STEADY_STOP).simulate() for row in DESIGNS}


# ------------------------------------------------------------------ the paper's designs
ANALYSIS = "| design | verdict over Ξ | margin m*"
ANALYSIS_ROWS = {"proposed, r = 2": "proposed_r2", "proposed, r = 5": "proposed_r5",
                 "(43) high-gain observer": "hgo", "(44) as printed": "lphgo",
                 "(44) with k·u injected": "lphgo_injected"}


@pytest.mark.parametrize("label", list(ANALYSIS_ROWS))
def test_certificates_of_the_paper_designs(label, certificates):
    """Verdict, m* (both bounds), critical omega and beta* (both bounds) of each design."""
    rows = table(ANALYSIS)
    cert = certificates[ANALYSIS_ROWS[label]]
    what = f"analysis table, {label}"
    assert verdict_of(cell(rows, label, 0)).startswith(cert.verdict), (what, cert.message)
    assert cert.rigorous and cert.decay_rate.certified
    if cell(rows, label, 1) == "0":  # (44) as printed: unstable at the nominal plant itself
        assert cert.margin == (0.0, 0.0) and "already at nominal" in cell(rows, label, 0)
        # the nominal member's zeros right of the axis, counted on certified intervals (the
        # argument principle in ball arithmetic), and its rightmost root right of the axis
        assert cert.witness.scale == 0.0 and cert.witness.proved
        assert spectral_abscissa(closed_loop(paper.table1_scenario("lphgo").plant,
                                             paper.table1_scenario("lphgo").law)) > 0
    else:
        bracket(f"{what}, m*", *cert.margin, cell(rows, label, 1))
    if cell(rows, label, 2) == "—":
        assert math.isnan(cert.critical_omega)
    else:
        check(f"{what}, critical omega", cert.critical_omega, cell(rows, label, 2))
    bracket(f"{what}, beta*", cert.decay_rate.lower, cert.decay_rate.upper, cell(rows, label, 3))


@pytest.mark.parametrize("label", ["proposed, r = 2", "proposed, r = 5"])
@pytest.mark.parametrize("column, parameter", [(4, "h"), (5, "mu")])
def test_certified_h_and_mu_margins(label, column, parameter, margins, scenarios):
    """"h proved" / "mu proved": the interval every value of which is proved robustly stable, and
    the value a witness is unstable at."""
    row = ANALYSIS_ROWS[label]
    m = margins[(row, parameter)]
    text = cell(table(ANALYSIS), label, column)
    what = f"analysis table, {label}, {parameter} interval"
    # every value of the interval proved, the upper one a witness confirmed by its roots
    assert m.certified and m.upper_confirmed and m.interval_complete, what
    start, lower, upper = figures(text)
    # the interval starts at the design (from the law itself) where the design is stable, else
    # at the search's stable scan value design / 1.5
    law = scenarios[row].law
    design_value = law.estimator.h if parameter == "h" else law.filter.mu
    expected = design_value if m.lower >= design_value else design_value / 1.5
    check(f"{what}, from", m.interval_proved[0], start, second=expected, rel=1e-12)
    check(f"{what}, to", m.interval_proved[1], lower, second=m.lower, rel=0)
    check(f"{what}, unstable at", m.upper, upper)
    assert m.witness is not None and scenarios[row].box.contains(m.witness.params, tol=1e-9)
    # the header's design values
    header = next(line for line in TEXT.splitlines() if line.startswith(ANALYSIS))
    design = re.search(rf"{'h' if parameter == 'h' else 'μ'} proved, every value \(design ([\d.]+)\)",
                       header)
    assert float(design.group(1)) == m.design_value


def test_the_analysis_sentences(certificates, margins, scenarios):
    r2, r5 = certificates["proposed_r2"], certificates["proposed_r5"]
    (rate,) = sentence(r"The r = 2 design decays at least as fast as e\^\{−([\d.]+) t\}")
    check("r = 2 decays at least as fast as", r2.decay_rate.lower, rate)
    h0, h, h_bad = sentence(r'"every h in \[([\d.]+), ([\d.]+)\] proved; a witness is unstable at '
                            r'([\d.]+)"')
    m5 = margins[("proposed_r5", "h")]
    assert m5.interval_complete
    check("r = 5 every h proved from", m5.interval_proved[0], h0)
    check("r = 5 every h proved up to", m5.interval_proved[1], h)
    check("r = 5 unstable at h =", m5.upper, h_bad)
    omega, scale, absc = sentence(r"loses stability first at ([\d.]+) rad/s, with the box scaled "
                                  r"to ([\d.]+)\. Its worst member, the corner \(−1, −2, 3, 1\), "
                                  r"has abscissa \+([\d.]+)\.")
    check("r = 5 loses stability at", r5.critical_omega, omega)
    check("r = 5 box scaled to", r5.margin[0], scale)
    scn = scenarios["proposed_r5"]
    corner = {"q3": -1.0, "q2": -2.0, "q1": 3.0, "q0": 1.0}
    # the decay-rate witness (the certificate's worst member) lies on the ray from the nominal
    # point to that corner, just inside it (the decay search stops at 1e-4 in beta)
    nominal = scn.box.nominal_point
    ray = (np.array([r5.decay_rate.witness.params[n] for n in scn.box.names]) - nominal) / (
        np.array([corner[n] for n in scn.box.names]) - nominal)
    assert np.ptp(ray) < 1e-6 and 0.999 < ray[0] <= 1.0, ray
    check("r = 5 worst corner's abscissa", spectral_abscissa(closed_loop(scn.box.plant_at(corner),
                                                                        scn.law)), absc)


# ------------------------------------------------------------------ Table 1 and the band
BAND_TABLE = "| design | e0 | e1 | e2 | e3 | at 500 rad/s (Table 1): e3 |"
BAND_ROWS = {"proposed, r = 2": "proposed_r2", "proposed, r = 5": "proposed_r5", "(43)": "hgo",
             "(44) injected": "lphgo_injected"}

#: the band worst against the 0.01 rad/s scan: Brent stops at 1e-4 relative in omega, which
#: costs a smooth maximum ~1e-8 of its gain, and the scan misses it by less (measured at most
#: 1.8e-8 apart); 1e-6 covers both and is 1e4 below the 1 % to catch
SCAN_REL = 1e-6
#: where: the scan's 0.01 rad/s spacing (2.5e-5 of 400 rad/s) and Brent's 1e-4 relative in omega
OMEGA_REL = 1e-4
#: the [30, 40] s sup against the exact amplitude |H(j500)|: sampling of the peak and the
#: leftover transient, measured at most 2e-5 relative (r = 5, e0); 1e-4 is 100x below 1 %
STEADY_REL = 1e-4


@pytest.mark.parametrize("label", list(BAND_ROWS))
def test_band_worst_table(label, band, table1_runs):
    row = BAND_ROWS[label]
    wc, (scan, where), h500 = band[row]
    rows = table(BAND_TABLE)
    assert label in rows, f"docs: no row {label!r} in the band table"
    cells = rows[label]
    what = f"band table, {label}"
    for i, name in enumerate(["e0", "e1", "e2", "e3"]):
        tokens = figures(cells[i])
        check(f"{what}, {name}", wc.gain_worst[name], tokens[0], second=scan[name], rel=SCAN_REL)
        if name == "e3":  # "3162 (at 437.5 rad/s)"
            check(f"{what}, e3 at", wc.omega_worst["e3"], tokens[1], second=where["e3"],
                  rel=OMEGA_REL)
    sup = table1_runs[row].summary(STEADY, ["e3"]).sup["e3"]
    check(f"{what}, at 500 rad/s (Table 1)", sup, cells[4], second=h500["e3"], rel=STEADY_REL)


def test_the_notch_sentence(band):
    r2, r5 = (sentence(r"e3 errors ([\d,]+)× \(r = 2\) and ([\d,]+)× \(r = 5\) larger than Table 1"))
    for row, token in (("proposed_r2", r2), ("proposed_r5", r5)):
        wc, (scan, _), h500 = band[row]
        ratio = wc.gain_worst["e3"] / h500["e3"]
        check(f"band worst over Table 1, {row}", ratio, token, second=scan["e3"] / h500["e3"],
              rel=SCAN_REL)


REPRODUCTION = "| row | paper e0 … e3 | ours, [30, 40] s | verdict |"
REPRODUCTION_ROWS = {"(41)+(43) high-gain observer": "hgo",
                     "(41)+(44) low-power HGO, as printed": "lphgo",
                     "(44) with k·u injected (not in paper)": "lphgo_injected",
                     "proposed, r = 2": "proposed_r2", "proposed, r = 5": "proposed_r5"}


@pytest.mark.parametrize("label", list(REPRODUCTION_ROWS))
def test_reproduction_table(label, table1_runs):
    """The paper's printed row (paper.py) and ours over [30, 40] s, as `reproduce` makes them."""
    row = REPRODUCTION_ROWS[label]
    cells = table(REPRODUCTION)[label]
    printed_row = paper.TABLE1_PRINTED[row]
    if printed_row is None:
        assert cells[0] == "—"
    else:
        assert [float(t) for t in figures(cells[0])] == list(printed_row)
    res = table1_runs[row]
    what = f"reproduction table, {label}"
    if row == "lphgo":  # "**unstable**: grows at 0.886 1/s": the fit of the run's envelope
        assert "unstable" in cells[1] and not res.ok
        check(f"{what}, growth rate", res.summary().growth_rate, figures(cells[1])[0])
        return
    loop = paper.table1_scenario(row).loop()
    h500 = np.abs(loop.select(inputs=["w"], outputs=OUTPUTS[:4]).transfer_matrix([500.0])[0, :, 0])
    sups = res.summary(STEADY, OUTPUTS[:4]).sups("e", 4)
    for i, (token, sup) in enumerate(zip(figures(cells[1]), sups, strict=True)):
        check(f"{what}, ours e{i}", sup, token, second=float(h500[i]), rel=STEADY_REL)


def test_r5_transient_over_the_papers_window(table1_runs):
    (token,) = sentence(r"The transient has not died out by 8 s: e3 over \[8, 20\] s is ([\d.]+)\.")
    assert WINDOW == (8.0, 20.0)
    res = table1_runs["proposed_r5"]
    sup = res.summary(WINDOW, ["e3"]).sup["e3"]
    # the direct path on the same grid: the two paths differ by their step errors (measured
    # 3.1e-6 relative); 1e-4 is 100x below the 1 % to catch
    direct = paper.table1_scenario("proposed_r5", t_final=WINDOW[1]).simulate(dt=res.dt, path="direct")
    assert res.path == "split" and direct.path == "direct"
    check("r = 5, e3 over [8, 20] s", sup, token, second=direct.summary(WINDOW, ["e3"]).sup["e3"],
          rel=1e-4)


# ------------------------------------------------------------------ the tuned design
TUNED_TABLE = "| | printed r = 5 (start) | tuned (r = 8) | required |"


def _f_to_z_closed_form(law, plant, omega: float) -> float:
    """|z0/f| = |Pi / (Q Pi + alpha k R S)| at j omega, by hand: Pi the filter's
    prod(mu sigma_j s + 1), S = sum d_i ((1 - e^{-s h}) / h)^i."""
    s = 1j * omega
    pi = np.prod([law.filter.mu * sg * s + 1 for sg in law.filter.sigma])
    dh = (1 - np.exp(-s * law.estimator.h)) / law.estimator.h
    big_s = sum(di * dh**i for i, di in enumerate(law.d))
    return abs(pi / (np.polyval(plant.Q, s) * pi + law.alpha * plant.k * np.polyval(plant.R, s) * big_s))


@pytest.fixture(scope="module")
def tuned():
    start, spec = load_design("tune_paper")
    scn = packaged_scenario("tune_paper_tuned")
    out = {"start": start, "spec": spec, "scn": scn,
           "cert": robust_stability_margin(scn.box, scn.law),  # m* and beta*
           "cert_beta": robust_stability_margin(scn.box, scn.law, beta=spec.decay_rate,
                                                decay_rate=False),
           "start_beta": robust_stability_margin(start.box, start.law, beta=spec.decay_rate,
                                                 decay_rate=False)}
    for key, s in (("wc", scn), ("start_wc", start)):
        loop = s.loop()
        out[key] = worst_case_band(loop, spec.band, "w", OUTPUTS)
        out[key + "_scan"], out[key + "_where"] = _scan(loop, OUTPUTS)
        out[key + "_f"] = abs(loop.select(inputs=["f"], outputs=["z0"]).transfer_matrix([1.0])[0, 0, 0])
    return out


def test_the_tuned_design_is_the_one_the_docs_describe(tuned):
    start, spec, scn = tuned["start"], tuned["spec"], tuned["scn"]
    # the start is the paper's r = 5 design (its column reuses the r = 5 analysis)
    r5 = paper.table1_scenario("proposed_r5")
    assert start.law == r5.law and start.box == r5.box and scn.box == start.box
    assert spec.band == BAND and scn.law.filter.r == 8
    law = scn.law
    # the shipped file, read directly: the loader must give the same law
    data = tomllib.loads(TUNED_TOML.read_text(encoding="utf-8"))["controller"]
    assert law.d == tuple(data["D"][::-1]) and law.filter.sigma == tuple(data["filter"]["sigma"])
    assert law.estimator.h == data["estimator"]["h"] and law.filter.mu == data["filter"]["mu"]
    alpha, d, h, r, mu, sigma = sentence(
        r"The tuned law is α = ([\d.]+), d = \(([\d., ]+)\), h = ([\d.]+) s, r = (\d), μ = ([\d.]+), "
        r"σ = \(([\d., ]+)\)")
    check("tuned alpha", law.alpha, alpha)
    for i, token in enumerate(figures(d)):  # d3 = 0.5 is exact in the file
        check(f"tuned d{i}", law.d[i], token, second=data["D"][::-1][i], rel=0)
    check("tuned h", law.estimator.h, h)
    assert int(r) == law.filter.r
    check("tuned mu", law.filter.mu, mu)
    for j, token in enumerate(figures(sigma)):
        check(f"tuned sigma{j + 1}", law.filter.sigma[j], token)


def test_the_tuned_table_certificates(tuned, certificates):
    rows = table(TUNED_TABLE)
    cert, cert_beta, start_beta = tuned["cert"], tuned["cert_beta"], tuned["start_beta"]
    r5 = certificates["proposed_r5"]
    spec = tuned["spec"]
    # certificate over Xi: "**unstable**, m* ∈ [0.9253, 0.9262]" | "**robustly stable**, m* ≥ 1.068"
    start_text, tuned_text = rows["certificate over Ξ (rigorous)"][:2]
    assert verdict_of(start_text).startswith(r5.verdict) and r5.verdict == "unstable"
    bracket("tuned table, start m*", *r5.margin, start_text)
    assert verdict_of(tuned_text).startswith(cert.verdict) and cert.verdict == "robustly stable"
    check("tuned table, tuned m* >=", cert.margin[0], figures(tuned_text)[0])
    # margin at the shift beta = 0.05: lower bounds, the tuned one a proof
    label = next(k for k in rows if k.startswith("margin at the shift β = "))
    assert float(figures(label)[0]) == spec.decay_rate
    start_text, tuned_text, required = rows[label]
    assert start_beta.rigorous and cert_beta.verdict == "robustly stable" and "(proof)" in tuned_text
    check("tuned table, start margin at beta", start_beta.margin[0], figures(start_text)[0])
    check("tuned table, tuned margin at beta >=", cert_beta.margin[0], figures(tuned_text)[0])
    assert figures(required) == ["1"] and cert_beta.margin[0] >= 1
    # robust decay rate beta*
    start_text, tuned_text, required = rows["robust decay rate β*"]
    bracket("tuned table, start beta*", r5.decay_rate.lower, r5.decay_rate.upper, start_text)
    assert cert.decay_rate.certified
    # the lower end is proved: its printed digits are pinned.  The upper end is a witness that a
    # float search found (its zero proved in ball arithmetic): where the search lands moves with
    # the machine and the library versions (0.0571 printed, 0.057163 on another machine), so it
    # is checked for what it is: a proved zero, above the proved end, within 1 % of the print
    dec = cert.decay_rate
    lo_printed, hi_printed = figures(tuned_text)[:2]
    check("tuned table, tuned beta*, lower", dec.lower, lo_printed)
    assert dec.witness is not None and dec.witness.proved, dec.witness
    assert dec.lower <= dec.upper == pytest.approx(float(hi_printed), rel=1e-2)
    assert float(figures(required)[0]) == spec.decay_rate <= cert.decay_rate.lower


def test_the_tuned_table_gains(tuned):
    rows = table(TUNED_TABLE)
    spec = tuned["spec"]
    for col, key in ((0, "start_wc"), (1, "wc")):
        wc, scan = tuned[key], tuned[key + "_scan"]
        what = f"tuned table, {key}"
        # band-worst |w -> e3| ("**0.01287** (at 584.6 rad/s)" in the tuned column)
        tokens = figures(rows["band-worst |w → e3|"][col])
        check(f"{what}, e3", wc.gain_worst["e3"], tokens[0], second=scan["e3"], rel=SCAN_REL)
        if col == 1:
            check(f"{what}, e3 at", wc.omega_worst["e3"], tokens[1], second=tuned[key + "_where"]["e3"],
                  rel=OMEGA_REL)
        for i, token in enumerate(figures(rows["band-worst |w → e0|, e1, e2"][col])):
            check(f"{what}, e{i}", wc.gain_worst[f"e{i}"], token, second=scan[f"e{i}"], rel=SCAN_REL)
        (token,) = figures(rows["band-worst |w → u|"][col])
        check(f"{what}, u", wc.gain_worst["u"], token, second=scan["u"], rel=SCAN_REL)
        # |f -> z(j1)| at the nominal plant; the closed form is the same rational function
        # evaluated another way (agreement to rounding; 1e-9 leaves room)
        f_label = next(k for k in rows if k.startswith("|f → z(j·1)|"))
        law, plant = tuned["scn" if col else "start"].law, tuned["scn" if col else "start"].plant
        check(f"{what}, |f -> z(j1)|", tuned[key + "_f"], figures(rows[f_label][col])[0],
              second=_f_to_z_closed_form(law, plant, 1.0), rel=1e-9)
    # the required column: the printed design's |w -> u| and the disturbance bound of the spec
    assert spec.band_gain == {"u": "start"}
    check("tuned table, required u", tuned["start_wc"].gain_worst["u"],
          figures(rows["band-worst |w → u|"][2])[0])
    assert tuned["wc"].gain_worst["u"] <= tuned["start_wc"].gain_worst["u"]
    f_label = next(k for k in rows if k.startswith("|f → z(j·1)|"))
    assert float(figures(rows[f_label][2])[0]) == spec.disturbance["max"] >= tuned["wc_f"]
    # "a factor 11.7 to spare: 2,750x below the printed design's band worst"
    spare, below = sentence(r"reached with a factor ([\d.]+) to spare: ([\d,]+)× below")
    (goal,) = figures(rows["band-worst |w → e3|"][2])
    e3, e3_start = tuned["wc"].gain_worst["e3"], tuned["start_wc"].gain_worst["e3"]
    check("tuned goal to spare", float(goal) / e3, spare)
    check("tuned below the printed design", e3_start / e3, below)


def test_the_tuned_table_certified_h_and_mu(tuned, margins):
    """The last two rows: the start's are r = 5's margins, the tuned ones computed here."""
    rows = table(TUNED_TABLE)
    scn, start = tuned["scn"], tuned["start"]
    design_of = {"h": lambda law: law.estimator.h, "mu": lambda law: law.filter.mu}
    for parameter, label in (("h", "h proved, every value, the rest fixed"),
                             ("mu", "μ proved, every value, the rest fixed")):
        start_text, tuned_text = rows[label][:2]
        m5 = margins[("proposed_r5", parameter)]
        start_value, value, design = figures(start_text)
        assert m5.interval_complete
        check(f"tuned table, start {parameter} proved from", m5.interval_proved[0], start_value)
        check(f"tuned table, start {parameter} proved to", m5.interval_proved[1], value)
        check(f"tuned table, start {parameter} design", m5.design_value, design,  # 0.05, 0.01
              second=design_of[parameter](start.law), rel=0)
        m = certified_margin(scn.box, scn.law, parameter)
        assert m.certified and m5.certified and m.interval_complete
        start_value, value, design = figures(tuned_text)
        check(f"tuned table, tuned {parameter} proved from", m.interval_proved[0], start_value)
        check(f"tuned table, tuned {parameter} proved to", m.interval_proved[1], value)
        check(f"tuned table, tuned {parameter} design", m.design_value, design,
              second=design_of[parameter](scn.law), rel=0)


def test_the_tuned_design_simulates_to_its_band_worst_gain(tuned):
    """"a 60 s simulation at the worst frequency gives sup |e3| over [50, 60] s of 0.0128670,
    equal to the exact gain to 3e-8"."""
    from quietloop._model._signal_base import Zero
    from quietloop._model._signal_tones import Sinusoids

    sup_text, gap_text = sentence(r"A 60 s simulation at the worst frequency gives sup \|e3\| over "
                                  r"\[50, 60\] s of ([\d.]+), equal to the exact gain to ([\d.e-]+) ")
    wc = tuned["wc"]
    omega, gain = wc.omega_worst["e3"], wc.gain_worst["e3"]
    res = tuned["scn"].with_(w=Sinusoids([1.0], [omega]), f=Zero(), z0=()).simulate(t_final=60.0)
    sup = res.sup("e3", 50.0)
    check("tuned 60 s simulation, sup e3 over [50, 60] s", sup, sup_text)
    # the claim itself, read as relative (the stricter reading; measured 7.6e-10)
    assert abs(sup - gain) <= float(gap_text) * gain, (sup, gain)


# ------------------------------------------------------------------ the batch
@pytest.fixture(scope="module")
def fig1_batch_verdict():
    """The certified verdict of the 10,000 plants of the documented batch (benchmarks/
    bench_simulate.py: samples=10_000, seed=0).  The batch's stable mask is this verdict and
    'the run finished'; simulating all of them costs 20 s, so only the unstable ones (and a
    60-plant batch, to tie the two together) are simulated here."""
    scn = paper.fig1_scenario()
    points = scn.box.sample(10_000, 0)
    return scn, points, np.asarray(point_stability(scn.box, scn.law, points), dtype=bool)


def test_the_batch_finds_31_unstable_plants_of_10000(fig1_batch_verdict):
    from quietloop.campaign import simulate_batch

    scn, points, stable = fig1_batch_verdict
    count, percent = sentence(r"In the 10,000-plant batch it finds (\d+) plants \(([\d.]+)%\) unstable; "
                              r"the envelope test finds none\.")
    assert int(count) == int((~stable).sum())
    check("batch percentage unstable", 100 * (~stable).mean(), percent,
          second=100 * int(count) / 10_000, rel=1e-12)
    # the batch decides by this verdict on box.sample(samples, seed): a 60-plant batch of the
    # same seed (its points are the first 60 of the 10,000) holds samples 23 and 49
    small = simulate_batch(scn, samples=60, seed=0, dt=2e-3, late_window=(10, 20), workers=1)
    np.testing.assert_array_equal(small.points, points[:60])
    assert small.verdict == "certificate" and small.status.tolist() == ["ok"] * 60
    np.testing.assert_array_equal(small.stable, stable[:60])
    # the envelope test finds none of the 31: they all finish and pass it
    bad = simulate_batch(scn, points=points[~stable], dt=2e-3, late_window=(10, 20), workers=1,
                         verdict="envelope")
    assert bad.stable.all() and set(bad.status.tolist()) == {"ok"}


# ------------------------------------------------------------------ where the figures are printed
def test_the_front_page_shows_the_papers_tables_and_the_guide_the_rest():
    """The README shows the reproduction and the certificates of the paper's designs; the other
    tables read here are on the guide's pages (each in one place: :func:`table` refuses two)."""
    front = FRONT_PAGE.splitlines()
    for header in (REPRODUCTION, ANALYSIS):
        assert sum(line.startswith(header) for line in front) == 1, header
    guide = [path.name for path in SOURCES[1:]]
    assert {"certificates.md", "tuning.md", "campaigns.md"} <= set(guide), guide
    for header in (BAND_TABLE, TUNED_TABLE):
        assert not any(line.startswith(header) for line in front), header
        table(header)  # found once, on a page of the guide
