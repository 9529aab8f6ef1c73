"""The compiled vehicle stepper: numba, parallel over the scenarios of a batch.

:func:`step_chunk_numba` has the signature and the effect of
:func:`.engine.step_chunk_numpy`. It contains no model arithmetic of its own:

* the plant step is :func:`.physics.vehicle_rk4` -- per corner the quarter
  car's :func:`mrsuspension.simulate.physics.stage_force` (Eq. 1-2 with the
  semi-active clip) at every RK4 stage and its tyre and stop forces
  (:func:`mrsuspension.dynamics.tire_force`, :func:`~mrsuspension.dynamics.stop_force`)
  -- traced once per vehicle structure (every corner with its tyre contact,
  tyre damping and stops, exact for the linear corner: :mod:`.codegen`)
  into straight-line code by :func:`.codegen.rk4_source` (same operations in
  the same order as the numpy path, in registers instead of small arrays:
  about twice as fast per core as compiling the looped form);
* the laws :func:`mrsuspension.control.laws.apply_law` and
  :func:`.control.modal_law`, the actuator :func:`mrsuspension.actuator.lag_step`
  the inverse model :func:`mrsuspension.simulate.physics.command_from_law`, the
  tyre and stop forces of the metrics, the contact state
  (:func:`mrsuspension.simulate.running.contact_step`), the running ISO 2631-1
  weighting filters (:func:`~mrsuspension.simulate.running.wk_step`: Wk on the
  seat and on each corner, We on pitch and roll) and settling states
  (:func:`~mrsuspension.simulate.running.settling_step`) are registered for compiled callers by :func:`mrsuspension.engine.jit.jitable`
  and compiled from their own source.

What the kernel body (:mod:`._kernel_body`) adds is the bookkeeping of the
numpy reference (ring buffers, zero-order hold, running metrics, divergence,
records) in the same operation order, and the tracks of the filtered-noise
roads (:class:`.engine.VehicleRoadPlan`): each side's front track stepped by
the quarter car kernel's recurrence (:func:`mrsuspension.counter_rng.ou_plant_step`
on the draws of :func:`mrsuspension.counter_rng.ou_increment`), the rear
wheels reading a ring of the front heights a wheelbase back -- the heights
:class:`.roads.TrackFeeder` gives, bit for bit, without a road chunk from
Python; the other roads are fed in chunks.

Lanes: the loop is over lane groups of :func:`.layout.vehicle_lanes` consecutive
scenarios (four, :data:`.layout.VEHICLE_LANES`, one ``<4 x double>`` register;
eight for the one corner, the quarter car's kernel's width), blocks of groups
on worker threads (:func:`mrsuspension.engine.threads.run_groups`), time-inner,
as in the quarter car's kernel. Per plant step the stepped tracks' draws and the fed
roads and, at a controller sample, each scenario's sensors and laws run lane by lane on
scalars; the tracks' recurrence, the corners' states the laws read, the
commands and desired forces from the laws' outputs (the inverse damper
model), the actuators' lag, the traced RK4 step (:func:`.codegen.rk4_source`
with ``lanes``), the running metrics (the Wk/We filters, settling, sums,
peaks, lift-off and contact state), the divergence check and the commit of
the new state advance the whole group at once on lanes
(:mod:`mrsuspension.engine.lanes`), and the predictor laws' predictions eight
lanes at once (two corners of a group of four, or the one corner of a group
of eight; the functions of :mod:`mrsuspension.control.predict`), each lane
rounding as the scalar code does, so the numbers are the ones the
scenario-by-scenario kernel gave, bit for bit; sensors and records run lane
by lane. The group's state, parameters and accumulators stay in (rows, lanes)
scratches for a whole chunk, read and written a row at a time by one vector
load or store (:func:`mrsuspension.engine.lanes.row_loader`).

A batch with a corner on the force reading (Eq. 3 read literally: the
magnitude of the damper force of one delay ago, with the present stroke
rate's sign) runs a variant of its own, whose traced step reads each
corner's flag and delayed force and whose body keeps the ring of |F| per
plant step, as the quarter car's does; the current reading's variant is
unchanged by it to the bit.

Compile cache: each vehicle structure (quarter, half, full) is the kernel
body plus its traced RK4 step, written to a module file of its own whose
name holds a hash of that text, of every source file it uses
(:func:`kernel_source_files`) and of the numba version
(:func:`mrsuspension.engine.jit.generated_module`); numba's own disk cache
(``cache=True``) stamps the compiled code with that file, so an edit of any
of those files recompiles.
"""
from __future__ import annotations

import os
from collections import namedtuple

import numpy as np

from .. import counter_rng
from ..actuator import lag_step
from ..control import laws
from ..control import predict
from ..control.preview import write_window
from ..dynamics import stop_force, tire_force
from ..engine import jit
from ..engine.threads import run_groups
from ..control.registry import law_spec
from ..errors import ParameterError
from ..estimation.health import fallback_command
from ..estimation.observer import sensor_lowpass_signals
from ..estimation.sample import body_velocity, record_sample, sensed_estimate, track_point
from ..simulate import physics as qphysics
from ..simulate.running import contact_step, settling_step, wk_step
from . import codegen, physics
from .control import KIND_MODAL, modal_law
from .layout import vehicle_lanes

__all__ = ["step_chunk_numba", "kernel_source_files", "VehicleKernelGrid", "VehicleKernelBatch",
           "VehicleKernelState", "VehicleKernelRecord", "VehicleKernelRoad"]

#: Step range, time grid and structure (body DOFs ``nb``, corners ``nc``) of one call.
VehicleKernelGrid = namedtuple("VehicleKernelGrid", "k0 k1 n_steps h sub record_every metrics_start_step nb nc")
#: The packed batch (:class:`.engine.VehicleBatch`), scenario first, C-contiguous;
#: ``P`` the flat RK4 parameters (:func:`.codegen.pack_params`).
VehicleKernelBatch = namedtuple("VehicleKernelBatch", "T P cp pc pd pdm static_load lkind params window oc ideal "
                                                      "delay_steps gain_rise gain_fall limits profile delay_tv force_reading "
                                                      "wk we seat settle_start rel_band settling")
#: The engine state, mutated in place.
VehicleKernelState = namedtuple("VehicleKernelState", "x cs cmd_buf hist_buf io alive diverged_at acc force_buf")
#: The corners' preview tracks (:class:`.engine.CornerPreview`).
VehicleKernelPreview = namedtuple("VehicleKernelPreview", "heights good look lat ts source tf")
#: The sensors and observers of a sensed batch (one row per corner; ``on[0]`` 0: none).
VehicleKernelSensing = namedtuple("VehicleKernelSensing", "on op os fp fs sp ss gain nbase act j0 kinds cols values "
                                                          "held meas meas_rec est_rec mode_rec bv bv_rec")
#: The records (empty arrays and ``do_record`` False for metrics only).
VehicleKernelRecord = namedtuple("VehicleKernelRecord", "do_record rec_x rec_b rec_c")
#: The road chunk of the fed scenarios (row ``zrow[s]`` of ``Z``) and the tracks the
#: kernel steps itself (:class:`.engine.VehicleRoadPlan`; ``z``, ``ring`` mutated in place).
VehicleKernelRoad = namedtuple("VehicleKernelRoad", "Z zrow own copy mute phi sigma base z0 delay corner_side "
                                                    "corner_rear z ring")

_SHARED = (physics.corner_value, physics.corner_state, laws.apply_law, modal_law, qphysics.command_from_law,
           qphysics.desired_force, qphysics.delayed_force_magnitude, lag_step, tire_force, stop_force, contact_step, wk_step, settling_step,
           write_window, sensed_estimate, sensor_lowpass_signals, fallback_command, record_sample, track_point,
           body_velocity, counter_rng.ou_increment, counter_rng.ou_plant_step, laws.predictive_decision,
           predict.predict_extrapolated, predict.predict_tabled, predict.road_ahead, predict.road_velocity_update)
for _f in _SHARED:
    jit.jitable(_f)

_HERE = os.path.dirname(os.path.abspath(__file__))
_BODY_FILE = os.path.join(_HERE, "_kernel_body.py")


def kernel_source_files() -> tuple[str, ...]:
    """Every source file the vehicle kernel is compiled from: the kernel body,
    this module, the tracer and the traced physics, every shared function's
    module and the modules those import from."""
    from .. import _layout, dynamics, model
    from ..engine import lanes
    from . import layout
    mods = (physics, codegen, layout, model, dynamics, predict, qphysics,   # the body imports through qphysics
            lanes, _layout)
    files = set(jit.source_files(*_SHARED)) | {os.path.abspath(m.__file__) for m in mods}
    files |= {_BODY_FILE, os.path.abspath(__file__), os.path.abspath(jit.__file__)}
    return tuple(sorted(files))


_KERNELS: dict = {}


def _kernel_for(nb: int, nc: int, partner, user_kinds: tuple[int, ...] = (), force: bool = False) -> object:
    """The chunk kernel of one vehicle structure (body DOFs, corners, anti-roll
    partners), set of registered laws and reading (``force``: some corner's
    delay acts on the force, Eq. 3 read literally).

    The RK4 step is :func:`.codegen.rk4_source` traced from
    :func:`.physics.vehicle_rk4`, appended to the text of :mod:`._kernel_body`
    as ``_rk4_step``, then the law dispatcher of the registered laws of kinds
    ``user_kinds`` (:func:`mrsuspension.engine.jit.law_dispatcher_source`, as
    in the quarter-car kernel); the module is written and imported by
    :func:`mrsuspension.engine.jit.generated_module` (one file, hence one
    disk-cache entry, per structure and set of registered laws).
    """
    laws_key = tuple((int(k), law_spec(k).func) for k in user_kinds)
    key = (int(nb), int(nc), tuple(int(p) for p in partner), laws_key, bool(force))
    if key in _KERNELS:
        return _KERNELS[key]
    tag = (f"nb{key[0]}_nc{key[1]}_p{''.join(str(p) for p in key[2])}" + ("_u" if user_kinds else "")
           + ("_force" if force else ""))
    with open(_BODY_FILE, encoding="utf-8") as fh:
        text = fh.read()
    marker = "\n_STRUCTURE_NC = 4\n"
    if marker not in text:  # pragma: no cover - the body's structure line
        raise ImportError("the vehicle kernel body lacks its _STRUCTURE_NC line")
    text = text.replace(marker, f"\n_STRUCTURE_NC = {key[1]}\n", 1)
    rk4 = codegen.rk4_source(*key[:3], name="_rk4_py", force=bool(force), lanes=True)
    text += ("\n\n" + rk4 + "\n\n_rk4_step = register_jitable(**NJIT)(_rk4_py)\n"
             + ("_HAS_FORCE = True\n" if force else ""))
    text += jit.law_dispatcher_source(user_kinds)
    inject, files = {}, set(kernel_source_files())
    for k in user_kinds:
        func = law_spec(k).func
        inject[f"_user_law_{int(k)}"] = func
        files |= set(jit.source_files(func))
    module = jit.generated_module(f"vehicle_{tag}", text, tuple(sorted(files)), inject)
    _KERNELS[key] = module._chunk_kernel
    return module._chunk_kernel


def _c(a, dtype=np.float64):
    return np.ascontiguousarray(a, dtype=dtype)


_EMPTY_RECORD = VehicleKernelRecord(False, np.zeros((0, 0, 0)), np.zeros((0, 0, 0)), np.zeros((0, 0, 0, 0)))


def _no_sensing() -> VehicleKernelSensing:
    f2 = np.zeros((0, 0))
    return VehicleKernelSensing(np.zeros(1), f2, f2, f2, f2, f2, f2, f2, np.zeros(0, np.uint64),
                                np.zeros((0, 0, 0), np.int8), np.zeros(1, np.int64), np.zeros(0, np.int64), f2, f2,
                                np.zeros((0, 0, 0)), f2, np.zeros((0, 0, 0)), np.zeros((0, 0, 0)),
                                np.zeros((0, 0), np.int8), f2, f2)


_EMPTY_SENSING = _no_sensing()


def _sensing_args(hook, k0: int, k1: int, grid) -> VehicleKernelSensing:
    """The hook's arrays (prepared rows) and the fault activity of the chunk's controller samples."""
    sub = int(grid.substeps)
    j0 = k0 // sub
    j1 = (k1 - 1) // sub + 1
    return VehicleKernelSensing(np.ones(1), hook.op, hook.os, hook.fp, hook.fs, hook.sp, hook.ss, hook.gain,
                                hook.nbase, hook.activity(j0, j1), np.array([j0], np.int64), hook.kinds, hook.cols,
                                hook.values, hook.held, hook.meas, hook.meas_rec, hook.est_rec, hook.mode_rec, hook.bv, hook.bv_rec)


def step_chunk_numba(k0, k1, n_steps, Z, grid, metrics_start_step, b, st, rec, sensing=None) -> None:
    """Compiled drop-in for :func:`.engine.step_chunk_numpy` (same arguments, same effect)."""
    user = []
    for k in np.unique(b.lkind):
        k = int(k)
        if k == KIND_MODAL or k in laws.BUILTIN_KINDS and k != laws.KIND_PYTHON:
            continue
        spec = law_spec(k)
        if k == laws.KIND_PYTHON or not spec.compiled:
            raise ParameterError(f"law {spec.name!r} is plain Python and runs on the numpy engine only; "
                                 "pass engine='numpy' (CLI: --engine numpy)")
        user.append(k)
    record = _EMPTY_RECORD if rec is None else VehicleKernelRecord(True, *rec)
    i64 = np.int64
    for name in ("x", "cs", "cmd_buf", "hist_buf", "io", "alive", "diverged_at", "acc", "force_buf", "road_z",
                 "road_ring"):
        setattr(st, name, _c(getattr(st, name)))
    rp = st.road
    force = bool(b.force_reading.any())
    kernel = _kernel_for(b.nb, b.nc, b.partner, tuple(user), force)
    P = codegen.pack_params(b.T, b.mass, b.cp, b.pd, b.ud, b.ideal, b.pc, b.force_reading if force else None)
    args = (VehicleKernelGrid(int(k0), int(k1), int(n_steps), float(grid.dt), int(grid.substeps),
                              int(grid.record_every), int(metrics_start_step), int(b.nb), int(b.nc)),
            VehicleKernelBatch(_c(b.T), P, _c(b.cp), _c(b.pc), _c(b.pd), _c(b.pdm), _c(b.static_load), _c(b.lkind, i64),
                               _c(b.params), _c(b.window, i64), _c(b.oc), _c(b.ideal),
                               _c(b.delay_steps, i64), _c(b.gain_rise), _c(b.gain_fall), _c(b.limits),
                               _c(b.profile), _c(b.delay_tv, i64), _c(b.force_reading), _c(b.wk), _c(b.we),
                               _c(b.seat), _c(b.settle_start), float(b.rel_band), bool(b.settling)),
            VehicleKernelState(st.x, st.cs, st.cmd_buf, st.hist_buf, st.io, st.alive, st.diverged_at,
                               st.acc, st.force_buf),
            VehicleKernelRoad(_c(Z), _c(rp.zrow, i64), _c(rp.own), _c(rp.copy), _c(rp.mute), _c(rp.phi),
                              _c(rp.sigma), _c(rp.base, np.uint64), _c(rp.z0), _c(rp.delay, i64),
                              _c(rp.corner_side, i64), _c(rp.corner_rear, i64), st.road_z, st.road_ring),
            VehicleKernelPreview(st.preview.heights, st.preview.good, _c(st.preview.look, i64),
                                 _c(st.preview.lat, i64), _c(st.preview.ts, i64), _c(st.preview.source, i64),
                                 st.preview.tf),
            record, _EMPTY_SENSING if sensing is None else _sensing_args(sensing, k0, k1, grid))
    run_groups(kernel, -(-b.n // vehicle_lanes(b.nc)), args)
    bad = ~np.isfinite(st.hist_buf)
    if bad.any():
        s_bad, corner = (int(v[0]) for v in np.nonzero(bad.any(axis=2)))
        raise ParameterError(f"the controller of scenario {s_bad} (corner {corner}) returned a non-finite "
                             f"output between t = {k0 * grid.dt:g} s and {k1 * grid.dt:g} s")


#: The kernel steps the tracks of the filtered-noise roads itself (:class:`.engine.VehicleRoadPlan`).
step_chunk_numba.steps_filtered_roads = True
