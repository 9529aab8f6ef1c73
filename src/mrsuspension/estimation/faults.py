"""Sensor-fault events applied to one controller sample's measurements, elementwise.

The schedule of the faults (kinds, channels, onsets, repetitions, random
delays) is :class:`mrsuspension.sensing.faults.FaultInjector`'s; it reduces a
schedule to a table of events and, per controller sample, an activity code
per event. :func:`apply_faults` then transforms the three readings of one
scenario exactly as the events say, in the schedule's order, so the numpy
reference, the compiled kernels and a recorded stream
(:func:`mrsuspension.sensing.faults.inject`) run one definition.

Event table (one row per event ``e``): ``kinds[e]`` (:data:`F_SET`: the
reading becomes ``values[e, c]`` -- NaN for ``nan``, full scale or the given
value for ``saturate``, 0 or the given value for ``dropout``; :data:`F_ADD`:
``values[e, c]`` is added -- ``bias``; :data:`F_HOLD`: the reading stays at
its value at the onset -- ``stuck``), ``cols[e, c]`` 1.0 where the event acts
on channel ``c``. Activity ``act[e]``: 0 inactive, 1 active,
2 active and this sample is the onset (``stuck`` takes its value here).
``held[e, c]``: the value a ``stuck`` event holds (state).
"""
from __future__ import annotations

__all__ = ["apply_faults", "F_SET", "F_ADD", "F_HOLD", "ACT_ON", "ACT_ONSET"]

F_SET = 0
F_ADD = 1
F_HOLD = 2
ACT_ON = 1
ACT_ONSET = 2


def apply_faults(meas, act, kinds, cols, values, held):
    """The faults active at this sample applied in place to ``meas`` (3 readings)."""
    for e in range(act.shape[0]):
        a = act[e]
        if a > 0:
            kd = kinds[e]
            for c in range(meas.shape[0]):
                if cols[e, c] > 0.5:
                    if kd == F_SET:
                        meas[c] = values[e, c]
                    elif kd == F_ADD:
                        meas[c] = meas[c] + values[e, c]
                    else:
                        if a == ACT_ONSET:
                            held[e, c] = meas[c]
                        meas[c] = held[e, c]
