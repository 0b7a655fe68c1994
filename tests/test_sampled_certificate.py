"""The sampled loop's certificate (quietloop.deploy.certify_sampled) against independent routes.

* its characteristic function equals ``det(zI - A)`` of the loop matrix that
  ``deploy.sampled_loop`` assembles (numpy), on the paper's designs (delayed differences, the
  observers, the injected one) and a physical plant;
* the plant's delta-domain enclosure over a piece holds every member's coefficients, computed
  from scipy's matrix exponential;
* the verdicts agree with the float spectral radius of the loop matrix at the vertices and a
  dense sample (a proved bound above all of them; a witness whose float radius is above 1),
  and a witness's exact sampled simulation grows at the rate its spectral radius says;
* the paper's r = 2 design, robustly stable in continuous time, is proved unstable when sampled
  at h/2 and robustly stable from h/3 on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from flint import acb, acb_mat, arb, ctx

from quietloop._errors import ParameterError
from quietloop._model._uncertainty import ParameterBox
from quietloop._scenario._scenario_file import packaged_scenario
from quietloop.deploy import certify_sampled, sampled_loop, sampled_ts_scan, simulate_sampled
from quietloop.deploy._law import discretize_law
from quietloop.deploy._sampled_plant import plant_enclosure
from quietloop.deploy._sampled_terms import controller_terms, rounded

H = 0.05


def _r2():
    return packaged_scenario("table1_proposed_r2")


def _float_radii(box: ParameterBox, law, ts: float, coeffs=None, samples: int = 200) -> np.ndarray:
    pts = np.vstack([box.vertices(), box.sample(samples, seed=7)])
    return np.array([sampled_loop(box.plant_at(p), law, ts, coefficients=coeffs).spectral_radius
                     for p in pts])


@pytest.mark.parametrize("name, ts", [("table1_proposed_r2", H / 10), ("table1_proposed_r5", H / 7),
                                      ("table1_hgo", 1e-3), ("table1_lphgo_injected", 2e-3),
                                      ("two_mass_spring", H / 10)])
def test_the_characteristic_function_is_the_loop_matrix_determinant(name, ts):
    scn = packaged_scenario(name)
    box, law = scn.box, scn.law
    coeffs = discretize_law(law, ts, warn=False)
    terms = controller_terms(coeffs)
    q = box.nominal_point + 0.37 * (box.upper - box.nominal_point)
    old = ctx.prec
    ctx.prec = 200
    try:
        enc = plant_enclosure(box, ts, q, q)
        A = sampled_loop(box.plant_at(q), law, ts).A
        for z in (0.9 + 0.3j, np.exp(0.01j), np.exp(0.3j), 0.999 * np.exp(2.0j), -1.0 + 0j):
            zz = acb(z.real, z.imag)
            d = (zz - 1) / ts
            a, b = terms.at(zz, d)
            D = sum((c * d**i for i, c in enumerate(enc.D0)), acb(0))
            N = sum((c * d**i for i, c in enumerate(enc.N0)), acb(0))
            G = D * a - N * b
            chi = zz ** (terms.buffer_len * terms.n_signals) * arb(ts) ** (enc.n + terms.n_states) * G
            # the reference: the determinant of the assembled loop matrix (numpy's expm for the
            # plant), computed in ball arithmetic from its float entries; what is left is those
            # entries' rounding (1e-16), amplified by the loop's conditioning: on and near the
            # unit circle, where the proofs live, 1e-10 or better; inside it (z = -0.5, where
            # z^-30 of the delays is 1e9) the float matrix itself is off by 1e-6
            M = acb_mat([[acb(complex(z if i == j else 0) - A[i, j]) for j in range(A.shape[0])]
                         for i in range(A.shape[0])])
            det = complex(M.det())
            assert abs(complex(chi) - det) <= 1e-9 * abs(det), (z, complex(chi), det)
    finally:
        ctx.prec = old


def _delta_coefficients(plant, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """``D_delta``, ``N_delta`` (ascending) of one member from scipy's expm (the reference)."""
    real = plant.realization()
    A, B, c = real.A, real.B1[:, :1], real.C1[0]
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A * ts, B * ts
    E = sla.expm(M)
    Ad, Gd = (E[:n, :n] - np.eye(n)) / ts, E[:n, n:] / ts
    D = np.poly(Ad)[::-1].real
    N = (np.poly(Ad - Gd @ c[None, :])[::-1] - D)[:n].real
    return D, N


@pytest.mark.parametrize("name", ["table1_proposed_r2", "two_mass_spring"])
def test_the_enclosure_over_a_piece_holds_every_member(name):
    scn = packaged_scenario(name)
    box, ts = scn.box, H / 10
    lo = box.nominal_point - 0.3 * (box.nominal_point - box.lower)
    hi = box.nominal_point + 0.3 * (box.upper - box.nominal_point)
    enc = plant_enclosure(box, ts, lo, hi)
    q0, rad = np.array(enc.centre), np.array(enc.radius)
    rng = np.random.default_rng(3)
    for q in [lo, hi, *(lo + (hi - lo) * rng.random(lo.size) for _ in range(20))]:
        D, N = _delta_coefficients(box.plant_at(q), ts)
        for ref, c0, grads in ((D, enc.D0, enc.dD), (N, enc.N0, enc.dN)):
            for i, r in enumerate(ref):
                # the mean-value form: c(q0) + sum_j dc/dq_j(piece) (q_j - q0_j), plus the
                # tail; the reference's own rounding (expm, np.poly) is ~1e-12 of the terms
                ball = c0[i] + sum((grads[j][i] * arb(float(q[j] - q0[j])) for j in range(q.size)
                                    if rad[j]), arb(0))
                slack = 1e-9 * (1 + abs(r)) + float(enc.tail_f.upper()) * 10
                assert abs(float(ball.mid()) - r) <= float(ball.rad()) + slack, (name, i, q)


def test_r2_at_h_over_10_is_proved_with_a_bound_above_every_sampled_member():
    scn = _r2()
    cert = certify_sampled(scn.box, scn.law, H / 10, margin=False)
    assert cert.verdict == "robustly stable" and cert.proved
    radii = _float_radii(scn.box, scn.law, H / 10)
    assert radii.max() < cert.rho_bound < 1.0
    # the search's worst is among the members, and the proof claims no more than the worst's
    # decay (the bound is the square root of the searched worst radius: half its decay rate)
    assert cert.rho_search >= radii.max() - 1e-12
    assert cert.rho_bound == pytest.approx(cert.rho_search ** 0.5, rel=1e-12)
    assert cert.decay_rate == pytest.approx(-math.log(cert.rho_bound) / (H / 10))
    d = cert.to_dict()
    assert d["verdict"] == "robustly stable" and d["witness"] is None


def test_r2_breaks_when_sampled_at_h_over_2_and_the_witness_grows_at_its_rate():
    scn = _r2()
    scan = sampled_ts_scan(scn.box, scn.law, n_max=3)
    verdicts = [c.verdict for _, c in scan.certificates]
    assert verdicts == ["unstable", "unstable", "robustly stable"]
    assert scan.largest_proved == pytest.approx(H / 3) == scan.all_smaller_proved
    for N, cert in scan.certificates[:2]:
        w = cert.witness
        assert w.outside >= 1 and w.spectral_radius > 1
        member = scn.box.plant_at(scn.box.point_dict(w.params))
        radius = sampled_loop(member, scn.law, H / N).spectral_radius
        assert radius == pytest.approx(w.spectral_radius, rel=1e-12)
    # the h/1 witness, simulated exactly (plant by expm between samples), without noise or
    # disturbance: its envelope grows at ln(rho)/Ts
    cert = scan.certificates[0][1]
    rate = math.log(cert.witness.spectral_radius) / H
    member = scn.at(cert.witness.params).with_(w=0.0, f=0.0)
    res = simulate_sampled(member, H, t_final=40.0)
    z, t = np.abs(res["z0"]), res.time
    # the envelope's growth between two late windows, 15 s apart (the slow mode dominates there;
    # a window's max is within one oscillation of the envelope, hence the tolerance)
    measured = math.log(z[(t > 35)].max() / z[(t > 20) & (t <= 25)].max()) / 15.0
    assert measured == pytest.approx(rate, rel=0.25)


def test_float_coefficients_are_rounded_and_shown_not_to_matter_here():
    scn = _r2()
    ts = H / 10
    dbl = discretize_law(scn.law, ts, warn=False)
    flt = rounded(dbl, "float")
    assert np.any(flt.Phi != dbl.Phi) and np.all(flt.Phi == flt.Phi.astype(np.float32))
    c_f = certify_sampled(scn.box, scn.law, ts, "float", margin=False)
    c_d = certify_sampled(scn.box, scn.law, ts, "double", margin=False)
    assert c_f.verdict == c_d.verdict == "robustly stable"
    # the rounding moves the worst member's spectral radius, by far less than the proof's room
    assert c_f.rho_search != c_d.rho_search
    assert abs(c_f.rho_search - c_d.rho_search) < 1e-6 < 1 - c_f.rho_bound
    radii = _float_radii(scn.box, scn.law, ts, coeffs=flt, samples=64)
    assert radii.max() < c_f.rho_bound


def test_a_box_without_uncertainty_and_bad_inputs():
    scn = _r2()
    point = ParameterBox(scn.plant, {})
    cert = certify_sampled(point, scn.law, H / 10)
    assert cert.verdict == "robustly stable" and cert.margin == (1.0, None)
    with pytest.raises(ParameterError, match="precision"):
        certify_sampled(scn.box, scn.law, H / 10, "half")
    with pytest.raises(ParameterError, match="nearest valid sample time"):
        certify_sampled(scn.box, scn.law, 0.003)
    with pytest.raises(ParameterError, match="decay_share"):
        certify_sampled(scn.box, scn.law, H / 10, decay_share=1.5)
    with pytest.raises(ParameterError, match="max_pieces"):
        certify_sampled(scn.box, scn.law, H / 10, max_pieces=0)
    with pytest.raises(ParameterError, match="n_max"):
        sampled_ts_scan(scn.box, scn.law, n_max=0)


def test_the_budget_gives_inconclusive_not_a_verdict():
    scn = _r2()
    cert = certify_sampled(scn.box, scn.law, H / 10, margin=False, max_pieces=1)
    assert cert.verdict == "inconclusive" and not cert.proved
    assert "ran out of pieces" in cert.reason and 0 <= cert.share_proved < 1


def test_the_margin_brackets_the_float_crossing():
    scn = _r2()
    cert = certify_sampled(scn.box, scn.law, H / 10, margin=True)
    lo, hi = cert.margin
    assert lo is not None and hi is not None and 1.0 <= lo < hi
    q0 = scn.box.nominal_point
    # the box scaled by the proved lower end: its vertices' sampled loops are all stable; and
    # the upper end holds a member proved unstable, so some vertex of that box is unstable too
    # or the crossing is inside (the float radius along the rays says which)
    for v in scn.box.vertices():
        assert sampled_loop(scn.box.plant_at(q0 + lo * (v - q0)), scn.law,
                            H / 10).spectral_radius < 1
    assert max(sampled_loop(scn.box.plant_at(q0 + hi * (v - q0)), scn.law, H / 10).spectral_radius
               for v in scn.box.vertices()) > 1


@pytest.mark.parametrize("name, ts", [("table1_proposed_r2", H / 10), ("table1_lphgo_injected", 2e-3)])
def test_the_controller_terms_derivative_is_the_centred_forms(name, ts):
    # the centred form in theta rests on da/dz, db/dz: against central differences
    scn = packaged_scenario(name)
    terms = controller_terms(discretize_law(scn.law, ts, warn=False))
    old = ctx.prec
    ctx.prec = 200
    try:
        for z in (np.exp(0.37j), 0.999 * np.exp(2.1j)):
            zz = acb(z.real, z.imag)
            a, b, da, db = terms.jet(zz, (zz - 1) / ts)
            a0, b0 = terms.at(zz, (zz - 1) / ts)
            assert complex(a) == pytest.approx(complex(a0), rel=1e-15)
            assert complex(b) == pytest.approx(complex(b0), rel=1e-15)
            e = 1e-7
            up, dn = acb((z + e).real, (z + e).imag), acb((z - e).real, (z - e).imag)
            fd_a = (terms.at(up, (up - 1) / ts)[0] - terms.at(dn, (dn - 1) / ts)[0]) / (2 * e)
            fd_b = (terms.at(up, (up - 1) / ts)[1] - terms.at(dn, (dn - 1) / ts)[1]) / (2 * e)
            # central differences in 200-bit arithmetic: error O(e^2 |f'''|), ~1e-10 relative here
            assert complex(da) == pytest.approx(complex(fd_a), rel=1e-8)
            assert complex(db) == pytest.approx(complex(fd_b), rel=1e-8)
    finally:
        ctx.prec = old


def test_a_proof_at_the_unit_circle_only_claims_no_radius():
    # a decay share of ~1 asks for the searched worst member's own radius, which no proof can
    # reach (that member's eigenvalue lies on it): the verdict then rests on |z| = 1 and says
    # so in every printout, claiming no radius below 1
    from quietloop.cli._export import sampled_statement
    from quietloop.designer._compute import sampled_head

    scn = _r2()
    cert = certify_sampled(scn.box, scn.law, H / 10, margin=False, decay_share=1 - 1e-12,
                           max_pieces=60)
    assert cert.verdict == "robustly stable" and cert.rho_bound == 1.0
    assert "strictly inside |z| < 1" in cert.format()
    assert "strictly inside |z| < 1" in sampled_statement(cert, True)
    assert "strictly inside |z| < 1" in sampled_head(cert)
