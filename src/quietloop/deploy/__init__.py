"""Deployment: the design as a streaming sampled controller, its sampled-data loop, C export.

* :class:`DiscreteController` — ``u = ctrl.step(y)``, O(1) per sample, exact
  ZOH discretization, ring buffer for the delayed samples, bad-sample policy
  (:class:`SamplePolicy`), ``reset()``, JSON state export/import;
* :func:`simulate_sampled`, :func:`sampled_loop`, :func:`largest_stable_ts` —
  the continuous plant in closed loop with it (exactly), and its stability;
* :func:`certify_sampled`, :func:`sampled_ts_scan` — the sampled loop, with the
  controller exactly as exported, proved robustly stable over the whole box (or a
  witness member proved unstable, :class:`SampledWitness`), at one sample time or at each
  ``h / N``;
* :func:`export_c` — C99 header and source with the same coefficients and
  policy; :class:`NativeController` runs the compiled code from Python.
"""

from ._codegen import CExport, export_c, validate_c_name
from ._controller import (
    FLAG_CLAMPED,
    FLAG_NONFINITE,
    FLAG_OUT_OF_RANGE,
    FLAG_OUTPUT_INVALID,
    FLAG_SENSOR_FAULT,
    DiscreteController,
    SamplePolicy,
)
from ._law import HOLD_CONVENTION, ControllerCoefficients, DiscretizationWarning, discretize_law
from ._native import CompileError, NativeController, compile_c, compile_driver, run_driver
from ._sampled_certificate import SampledCertificate, SampledWitness, certify_sampled
from ._sampled_loop import (
    SampledLoop,
    SampledResult,
    StableTs,
    controller_from_scenario,
    largest_stable_ts,
    sampled_loop,
    simulate_sampled,
)
from ._sampled_scan import SampledScan, sampled_ts_scan

__all__ = [
    "FLAG_CLAMPED",
    "FLAG_NONFINITE",
    "FLAG_OUTPUT_INVALID",
    "FLAG_OUT_OF_RANGE",
    "FLAG_SENSOR_FAULT",
    "HOLD_CONVENTION",
    "CExport",
    "CompileError",
    "ControllerCoefficients",
    "DiscreteController",
    "DiscretizationWarning",
    "NativeController",
    "SamplePolicy",
    "SampledCertificate",
    "SampledLoop",
    "SampledResult",
    "SampledScan",
    "SampledWitness",
    "StableTs",
    "certify_sampled",
    "compile_c",
    "compile_driver",
    "controller_from_scenario",
    "discretize_law",
    "export_c",
    "largest_stable_ts",
    "run_driver",
    "sampled_loop",
    "sampled_ts_scan",
    "simulate_sampled",
    "validate_c_name",
]

