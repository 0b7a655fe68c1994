"""Analyses of closed loops: roots, stability over the box, margins, noise gains.

Each answer says what it rests on: a proof (a certificate whose conditions are checked in
ball arithmetic, rounding included), a certified root computation, or a search.

Stability of one loop or of given plants
    :func:`loop_stability`, :func:`points_stability` (:class:`StabilityResult`);
    :func:`rightmost_roots`, :func:`spectral_abscissa` (:class:`RootsResult`), certified
    rightmost characteristic roots of retarded delay loops.
Stability over the whole box Xi
    :func:`robust_stability_margin` (:class:`CertificateResult`, the value-set
    certificate, its :class:`Verdict` and :class:`Witness`), :func:`robust_decay_rate`
    (:class:`DecayRateResult`),
    :func:`point_stability`, :func:`robust_stability` (a search over the box,
    :class:`RobustSearchResult`), :func:`ideal_loop_robustness` (the delay-free ideal
    loop, Kharitonov / Routh-Hurwitz).
Margins
    :func:`certified_margin` and :func:`margin_sweep` (:class:`MarginResult`): how far a
    design parameter (h, mu, alpha, ...) can move with the certificate still proving it;
    :func:`prove_parameter_interval` (:class:`IntervalProof`): every h (or mu) of an interval
    proved robustly stable, h or mu an interval variable of the family.
Noise and frequency responses
    :func:`worst_case_gain` (:class:`WorstCaseGainResult`, over the box and a band, proved
    with ``rigorous=True``), :func:`frequency_response`, :func:`steady_state_amplitude`,
    :func:`worst_case_band`, :func:`condition4_lhs` (Theorem 2's condition).
Figures
    :func:`plot_certificate`, :func:`plot_margin_curve`, :func:`value_set`,
    :func:`draw_value_set`.
"""

from ._certificate._certificate import (
    CertificateResult,
    DecayRateResult,
    Verdict,
    point_stability,
    robust_decay_rate,
    robust_stability_margin,
)
from ._certificate._certificate_plot import draw_value_set, plot_certificate, plot_margin_curve, value_set
from ._certificate._certified_margins import MarginResult, certified_margin, margin_sweep, tunable_parameters
from ._certificate._interval_parameter import IntervalProof, prove_parameter_interval
from ._certificate._polynomial import (
    IdealLoopResult,
    ideal_loop_robustness,
    kharitonov_polynomials,
    routh_hurwitz,
)
from ._certificate._robust import RobustSearchResult, loop_abscissa, robust_stability
from ._certificate._stability import STABILITY_TOL, StabilityResult, loop_stability, points_stability
from ._certificate._witness import Witness
from ._characteristic._roots import RootSearchError, RootsResult, rightmost_roots, spectral_abscissa
from ._frequency._band import BandWorstCaseResult, worst_case_band
from ._frequency._frequency import FrequencyResult, frequency_response
from ._frequency._noise import condition4_lhs
from ._frequency._steady_state import SteadyStateResult, steady_state_amplitude
from ._gains._worst_gain import WorstCaseGainResult, worst_case_curve, worst_case_gain

__all__ = [
    "STABILITY_TOL",
    "BandWorstCaseResult",
    "CertificateResult",
    "DecayRateResult",
    "FrequencyResult",
    "IdealLoopResult",
    "IntervalProof",
    "MarginResult",
    "RobustSearchResult",
    "RootSearchError",
    "RootsResult",
    "StabilityResult",
    "SteadyStateResult",
    "Verdict",
    "Witness",
    "WorstCaseGainResult",
    "certified_margin",
    "condition4_lhs",
    "draw_value_set",
    "frequency_response",
    "ideal_loop_robustness",
    "kharitonov_polynomials",
    "loop_abscissa",
    "loop_stability",
    "margin_sweep",
    "plot_certificate",
    "plot_margin_curve",
    "point_stability",
    "points_stability",
    "prove_parameter_interval",
    "rightmost_roots",
    "robust_decay_rate",
    "robust_stability",
    "robust_stability_margin",
    "routh_hurwitz",
    "spectral_abscissa",
    "steady_state_amplitude",
    "tunable_parameters",
    "value_set",
    "worst_case_band",
    "worst_case_curve",
    "worst_case_gain",
]

# the default certifier of the tuner and of the campaigns' verdicts: the certificate module,
# whose functions (robust_stability_margin, robust_decay_rate, point_stability, ...) they call
from ._certificate import _certificate as certifier  # noqa: F401

# names the other packages use (their face of this package)
from ._certificate._certify_report import (  # noqa: F401
    CertifyReport,
    JsonReport,
    certify_designs,
    require_box,
    witness_text,
)
from ._certificate._subdivision import MAX_BOXES, TIME_LIMIT  # noqa: F401
from ._characteristic._exclusion import M_SLACK  # noqa: F401
from ._characteristic._family import characteristic_family  # noqa: F401
from ._characteristic._zero_count import reference_abscissa  # noqa: F401
from ._frequency._band import check_band  # noqa: F401
from ._gains._member_gain import member_cloud  # noqa: F401
