"""Damper lab: response time (Section IV), Sigmoid identification (Eq. 1-2),
and rig runs against simulation (Section VI, Tables 8-10).

* :mod:`.io` -- lab CSV files with unit headers and column maps; damper files
  (:func:`load_damper`, :func:`save_damper`) that ``simulate`` / ``reproduce``
  accept with ``--damper FILE``.
* :mod:`.response` -- 95 % and 63.2 % response times of current steps, fitted
  lags, the recommended :class:`~mrsuspension.params.Actuator`.
* :mod:`.identify` -- Eq. 1-2 by nonlinear least squares, per current and
  jointly, with confidence intervals and NRMSE / R^2 per current.
* :mod:`.boucwen` -- the modified Bouc-Wen model of Spencer et al. (1997), an
  independent source of test loops.
* :mod:`.synthetic` -- records with known truth for examples and tests.
* :mod:`.compare` -- a rig run replayed in simulation, Tables 8-10 layout.
"""
from __future__ import annotations

from .boucwen import SpencerBoucWen, simulate_bouc_wen
from .compare import RunComparison, compare_run, comparison_table, plot_psd
from .identify import IdentificationResult, SigmoidFit, fit_sigmoid, plot_loops, velocity_model
from .io import LabRecord, load_damper, read_record, save_damper, write_record
from .response import ResponseAnalysis, StepResponse, analyze_response, detect_steps, plot_response

__all__ = ["LabRecord", "read_record", "write_record", "load_damper", "save_damper",
           "ResponseAnalysis", "StepResponse", "analyze_response", "detect_steps",
           "plot_response", "IdentificationResult", "SigmoidFit", "fit_sigmoid",
           "velocity_model", "plot_loops", "SpencerBoucWen", "simulate_bouc_wen",
           "RunComparison", "compare_run", "comparison_table", "plot_psd"]
