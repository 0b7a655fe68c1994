"""A certificate's witness is a :class:`~quietloop.analysis.Witness` (issue 30): named, typed
fields, and the same JSON record as the dict it replaced (keys, order, values)."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

import quietloop
from quietloop._errors import ParameterError
from quietloop._lib import dumps
from quietloop.analysis import Witness, robust_stability_margin
from quietloop.analysis._certificate._member_search import MemberSearch
from quietloop.deploy import SampledWitness

#: the records' keys, in order: the value sets' witness, the reference member's (no root is
#: located, so no radius), and a nonlinear family's (how it was found)
VALUE_SETS = ["params", "root", "scale", "root_radius", "proved", "abscissa"]
REFERENCE = ["params", "root", "scale", "proved", "abscissa"]
SEARCH = [*VALUE_SETS, "found_by"]


def test_a_witness_round_trips_its_record_and_its_json():
    w = Witness(params={"q3": -1.0, "q1": 3.0}, root=0.0677 + 4.05j, scale=0.99,
                root_radius=4e-9, proved=True, abscissa=0.0677)
    d = w.to_dict()
    assert list(d) == VALUE_SETS
    assert d == {"params": {"q3": -1.0, "q1": 3.0}, "root": [0.0677, 4.05], "scale": 0.99,
                 "root_radius": 4e-9, "proved": True, "abscissa": 0.0677}
    assert Witness.from_dict(d) == w
    assert Witness.from_dict(json.loads(dumps(d))) == w
    ref = Witness(params={"q3": 0.0}, scale=0.0, proved=True)
    assert list(ref.to_dict()) == REFERENCE and Witness.from_dict(ref.to_dict()) == ref
    found = dataclasses.replace(w, abscissa=None, found_by="search over 80 members")
    assert list(found.to_dict()) == SEARCH and Witness.from_dict(found.to_dict()) == found
    # roots that could not be certified: a NaN abscissa, kept, and null in strict JSON
    unsure = Witness(params={"k": 1.5}, scale=0.5, proved=False, abscissa=math.nan)
    assert math.isnan(unsure.to_dict()["abscissa"]) and not unsure.finite_abscissa
    assert json.loads(dumps(unsure.to_dict()))["abscissa"] is None


def test_a_witness_is_typed_frozen_and_refuses_a_radius_without_a_root():
    w = Witness(params={"k": 2}, root=(1 + 2j), scale=1, proved=1, root_radius=1)
    assert w.params == {"k": 2.0} and isinstance(w.params["k"], float)
    assert isinstance(w.scale, float) and w.proved is True and isinstance(w.root_radius, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        w.scale = 2.0  # type: ignore[misc]
    with pytest.raises(ParameterError, match="root_radius"):
        Witness(params={}, scale=1.0, proved=True, root_radius=1e-9)
    with pytest.raises(ParameterError, match="lacks proved"):
        Witness.from_dict({"params": {}, "scale": 1.0})


def test_the_certificates_json_keeps_its_witness_records():
    """``CertificateResult.to_dict()["witness"]`` (and the decay rate's) as before issue 30."""
    r5 = quietloop.packaged_scenario("table1_proposed_r5")
    cert = robust_stability_margin(r5.box, r5.law)
    assert isinstance(cert.witness, Witness) and isinstance(cert.decay_rate.witness, Witness)
    d = cert.to_dict()
    assert list(d["witness"]) == VALUE_SETS and d["witness"] == cert.witness.to_dict()
    assert list(d["decay_rate"]["witness"]) == VALUE_SETS
    assert d["witness"]["params"] == cert.witness.params and list(cert.witness.params) == list(
        r5.box.names)
    assert d["witness"]["root"] == [cert.witness.root.real, cert.witness.root.imag]
    assert d["witness"]["proved"] is True and d["decay_rate"]["upper_proved"] is True
    json.loads(dumps(d))
    # the paper's LP-HGO design is unstable at the nominal plant: the reference member
    lp = quietloop.packaged_scenario("table1_lphgo")
    at_nominal = robust_stability_margin(lp.box, lp.law, decay_rate=False)
    assert at_nominal.witness.scale == 0.0 and at_nominal.witness.root is None
    assert list(at_nominal.to_dict()["witness"]) == REFERENCE
    # the search's member of a nonlinear family
    member = MemberSearch({"ks": 2.0}, 1.04, (1.04, 10.9), 1e-8, 0.77, 80)
    assert list(member.witness().to_dict()) == SEARCH
    assert member.witness().found_by == "search over 80 members"


def test_a_sampled_witness_writes_the_same_record():
    w = SampledWitness(params={"q3": -1.0, "q1": 3.0}, outside=2, spectral_radius=1.02,
                       eigenvalue=1.01 + 0.14j)
    d = w.to_dict()
    assert list(d) == ["params", "outside", "spectral_radius", "eigenvalue"]
    assert d == {"params": {"q3": -1.0, "q1": 3.0}, "outside": 2, "spectral_radius": 1.02,
                 "eigenvalue": [1.01, 0.14]}
