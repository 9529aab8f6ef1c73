"""State estimation in the loop, elementwise: the Kalman observer's step, the
measurement plausibility and health checks with their degraded mode, the
sensor-fault transformation and one controller sample of the sensed loop.

Every function here is written elementwise (arithmetic, row indexing,
``range`` loops), so one source runs in both simulation engines (the numpy
reference calls it compiled per scenario; the compiled kernels inline it), in
the runtime (numba or Python scalars) and, translated, in the exported C. The
set-up -- sensor models, observer design, fault schedules -- is
:mod:`mrsuspension.sensing`'s.

* :mod:`.observer` -- predict and correct of the Kalman observer.
* :mod:`.health` -- plausibility, masked update, observer health, fallback.
* :mod:`.faults` -- fault events applied to one sample's measurements.
* :mod:`.sample` -- one controller sample of the sensed loop (the sensors'
  low-pass, the measurement with its noise and faults, the observer).
"""
from .faults import apply_faults
from .health import fallback_command, guarded_correct
from .observer import applied_force_estimate, observer_correct, observer_predict, sensor_lowpass_signals
from .sample import estimate_all, sensed_estimate

__all__ = ["sensed_estimate", "estimate_all", "sensor_lowpass_signals", "observer_predict", "observer_correct",
           "applied_force_estimate", "guarded_correct", "fallback_command", "apply_faults"]
