"""The batched vehicle engine: scenarios, packing, the driver and the numpy reference stepper.

Per controller sample (every ``substeps`` plant steps, zero-order hold), for
each corner: the corner's law (:func:`mrsuspension.control.laws.apply_law`
on the corner's states, or the modal skyhook) -> inverse damper model ->
the corner's current ring buffer. Per plant step and corner: delayed
current (ring-buffer read) -> asymmetric lag
(:func:`mrsuspension.actuator.lag_step`); then one RK4 step of the whole car
(:func:`.physics.vehicle_rk4`, damper forces at every stage; each corner's
tyre contact and travel stops), running metrics (with each corner's flights
and stop contact, :func:`mrsuspension.simulate.running.contact_step`; the
ISO 2631-1 weighted channels of :mod:`.comfort` -- the seat's vertical
acceleration through Wk, pitch and roll through We -- and each corner's Wk and
settling states, :func:`~mrsuspension.simulate.running.wk_step` and
:func:`~mrsuspension.simulate.running.settling_step`, the quarter car's) and
the divergence check.

With sensors in the loop (:func:`run_vehicles` ``sensors``) each corner's
law reads its own observer's estimates instead of the true corner state
(:func:`mrsuspension.estimation.sample.sensed_estimate`, the quarter car's
sensed sample, one row per corner; on a half or full car the body velocity
through :func:`mrsuspension.estimation.sample.body_velocity`), and the rear
corners' wheelbase window is the front corner's road reconstructed from its
observer and wheel accelerometer
(:func:`mrsuspension.estimation.sample.track_point`).

The stepper of the compiled kernel (:mod:`.kernel`) has the signature of
:func:`step_chunk_numpy` and runs the same elementwise functions; it steps
the tracks of the filtered-noise roads itself (:class:`VehicleRoadPlan`), the
driver feeds the other roads (and every road of the numpy reference) in
chunks from :class:`.roads.TrackFeeder`, the next chunk generated in a thread
while the stepper runs. A quarter
car is the one-corner case: the arithmetic is that of
:mod:`mrsuspension.simulate` (``tests/test_vehicle_engine.py`` compares them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np

from ..control import Controller, Passive, laws
from ..control.preview import PREVIEW_AT
from ..dynamics import PLANT_FIELDS, stop_force, tire_force
from .._validate import batch, flag, run_arguments
from ..errors import ParameterError, ParameterTypeError
from ..estimation.sample import (BV_V, SP_DELAY, SS_U, TF_LEN, body_velocity, body_velocity_settings, track_point,
                                 track_settings)
from ..mathfn import use_compiled_ufunc
from ..params import SigmoidDamper
from ..simulate import physics as qphysics
from ..simulate import running
from ..simulate.running import WK_SECTIONS, accumulate_corner, wk_step
from ..engine.driver import check_record_memory, chunk_bounds, drive
from ..simulate.engine import (LONG_CHUNK_STEPS, SETTLING_REL_BAND, actuator_step, divergence_step, law_groups,
                               law_outputs)
from ..simulate.scenario import (checked_delay_profile, corner_actuator, delay_profile_steps, make_grid,
                                 pack_corner)
from .control import KIND_MODAL, ModalSkyhook, PerCorner, modal_law
from .comfort import seat_geometry
from .layout import ACC_COUNT, CHANNELS, CORNER_ACC, N_ACC, N_CH, NB_MAX, acc_index
from .model import corner_plant_arrays, corner_quarter_cars
from .params import VehicleModel
from .physics import N_CP, corner_forces, corner_state, corner_value, vehicle_rhs, vehicle_rk4
from .roads import CORNER_TRACKS, TrackFeeder, VehicleRoad

__all__ = ["VehicleScenario", "VehicleBatch", "pack_vehicles", "run_vehicles", "step_chunk_numpy", "auto_engine",
           "N_ACC", "acc_index", "N_CH", "CHANNELS", "CHUNK_STEPS"]

CHUNK_STEPS = 4000

#: Default model error [m/s^2] of a half/full-car corner observer's body acceleration
#: (:class:`mrsuspension.sensing.KalmanObserver` ``body_acc_model_std``): the corner's
#: quarter car misses the other corners' forces on the rigid body. Set on road seeds 0-4
#: (examples/vehicle_full.toml, ISO C, 20 m/s, 28 ms, MR dampers replacing c_s, 5 s): the
#: smallest of 0.1 / 0.3 / 1 / 3 m/s^2 with no observer reset from the innovation check
#: (0.1: 2046-2302 resets in 25 corner-records; 0.3: 259-443; 1 and 3: none, the same a_b).
VEHICLE_BODY_ACC_MODEL_STD = 1.0

#: Default crossover [Hz] of the body velocity a half/full-car corner's law reads
#: (:class:`mrsuspension.sensing.KalmanObserver` ``body_velocity_crossover``,
#: :func:`mrsuspension.estimation.sample.body_velocity`): with the accelerometer
#: discounted by :data:`VEHICLE_BODY_ACC_MODEL_STD` the observer's body velocity is
#: the quarter car's (on seeds 0-2 with ``mpc``, both high-passed by a 0.2 s moving
#: average: regression slope 0.55-0.73 on the true one, error 43-66 % of its RMS;
#: the filter at 0.1-0.3 Hz: slope 1.00, error 3-8 %). Set on the seeds and car of
#: :data:`VEHICLE_BODY_ACC_MODEL_STD` (5 s, metrics from 1 s), rear a_b RMS
#: [m/s^2] of ``mpc`` without / with the wheelbase window: observer's velocity
#: 1.303 / 1.131; filter at 0.1 Hz 1.331 / 1.144, 0.3 Hz 1.289 / 1.099, 0.6 Hz 1.293 /
#: 1.091, 1 Hz 1.296 / 1.093, 2 Hz 1.299 / 1.101, 4 Hz 1.301 / 1.109 (true states:
#: 1.296 / 1.083). At 0.6 Hz without a window ``skyhook`` 1.929 -> 1.924 (rear tyre
#: load 1144 -> 1121 N), ``pred_lqr`` 1.345 -> 1.312 (1071 -> 1076 N). The cost: a
#: 0.5 m/s^2 bias step on every body accelerometer from 1 s (``mpc`` with the
#: window, seeds 100-102, 5 s) raises the corners' mean a_b RMS from 1.121 to 1.235
#: m/s^2, where with the observer's velocity it stays at 1.159.
VEHICLE_BODY_VELOCITY_CROSSOVER_HZ = 0.6

#: |state| beyond these marks divergence: 1 m of travel or stroke, 1 rad, 50 m/s, 50 rad/s.
_LIMIT_POS, _LIMIT_ANGLE, _LIMIT_VEL = 1.0, 1.0, 50.0


@dataclass(frozen=True)
class VehicleScenario:
    """One vehicle simulation case.

    Parameters
    ----------
    vehicle : VehicleModel
    controller : PerCorner, ModalSkyhook or Controller
        A plain Controller runs per corner (:class:`~.control.PerCorner`).
    road : VehicleRoad or Road
        A plain road becomes ``VehicleRoad(road)`` (identical tracks, both sides).
    passive_damping : bool
        Keep each corner's c_s beside its MR damper (Eq. 3); False: the MR
        dampers replace c_s. The passive controller always keeps c_s.
    ideal_actuator : bool
        Apply the desired force itself (delayed and lagged), for law tests.
    preview : bool
        Wheelbase preview: the rear corners' laws get the window of the road
        their wheels meet over the next L / v (:mod:`.control`).
    delay_profile : array, optional
        Time-varying actuator delay tau(t) [s] at each controller sample,
        applied to every corner in place of its ``actuator.delay`` (as
        :class:`mrsuspension.simulate.Scenario`'s); within every corner's
        ``actuator.max_delay``.
    preview_sensor : PreviewSensor, optional
        A preview sensor ahead of the front axle
        (:class:`mrsuspension.preview_sensor.PreviewSensor`): every corner's law
        gets the window of its scans, the front corners ``lookahead_s`` ahead,
        the rear ones ``lookahead_s`` + L / v ahead (the same scans, reaching
        the rear wheel later). Not together with ``preview``.
    x0 : array (nx,), optional
        Initial state ``[q, s, dq, ds]``.
    label : str
    model_vehicle : VehicleModel, optional
        The vehicle the laws are designed and predict with (each corner's
        quarter car, the modal distribution, the observers) when it differs
        from the plant: model mismatch. Same kind as ``vehicle``. Default: the
        plant's own.
    model_damper : SigmoidDamper, optional
        The damper model of every corner's law, inverse model and observer.
        Default: each corner's damper of ``model_vehicle`` (else of the plant).
    """

    vehicle: VehicleModel = field(default_factory=VehicleModel)
    controller: Any = field(default_factory=Passive)
    road: Any = None
    passive_damping: bool = True
    ideal_actuator: bool = False
    preview: bool = False
    preview_sensor: Any = None
    delay_profile: Any = None
    x0: Any = None
    label: str = ""
    model_vehicle: Any = None
    model_damper: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle, VehicleModel):
            raise ParameterTypeError(f"`vehicle` must be a VehicleModel (got {type(self.vehicle).__name__})")
        if self.model_vehicle is not None:
            if not isinstance(self.model_vehicle, VehicleModel):
                raise ParameterTypeError(f"`model_vehicle` must be a VehicleModel (got "
                                         f"{type(self.model_vehicle).__name__})")
            if self.model_vehicle.kind != self.vehicle.kind:
                raise ParameterError(f"`model_vehicle` must be a {self.vehicle.kind} car like `vehicle` "
                                     f"(got {self.model_vehicle.kind!r})")
        if self.model_damper is not None and not isinstance(self.model_damper, SigmoidDamper):
            raise ParameterTypeError(f"`model_damper` must be a SigmoidDamper (got {type(self.model_damper).__name__})")
        for name in ("passive_damping", "ideal_actuator", "preview"):
            object.__setattr__(self, name, flag(name, getattr(self, name)))
        if not isinstance(self.label, str):
            raise ParameterTypeError(f"`label` must be a string (got {type(self.label).__name__})")
        if isinstance(self.controller, Controller):
            object.__setattr__(self, "controller", PerCorner(self.controller))
        if not isinstance(self.controller, (PerCorner, ModalSkyhook)):
            raise ParameterTypeError(f"`controller` must be a Controller, PerCorner or ModalSkyhook "
                                     f"(got {type(self.controller).__name__})")
        if self.delay_profile is not None:
            object.__setattr__(self, "delay_profile", checked_delay_profile(
                self.delay_profile, min(c.actuator.max_delay for c in self.vehicle.corners),
                "the corners' max_delay"))
        if self.preview and self.vehicle.kind == "quarter":
            raise ParameterError("`preview` (wheelbase preview) needs a half or full car: a quarter car has no "
                                 "rear wheel to read the road its front wheel passed; give `preview_sensor` "
                                 "(a sensor ahead of the wheel) instead")
        if self.preview_sensor is not None:
            from ..preview_sensor import PreviewSensor
            if not isinstance(self.preview_sensor, PreviewSensor):
                raise ParameterTypeError(f"`preview_sensor` must be a PreviewSensor (got "
                                         f"{type(self.preview_sensor).__name__})")
            if self.preview:
                raise ParameterError("give `preview` (the rear laws read the front road passed) or "
                                     "`preview_sensor` (every corner reads the sensor), not both")
        if self.road is None:
            from ..roads import Bump
            object.__setattr__(self, "road", Bump())
        if not isinstance(self.road, VehicleRoad):
            object.__setattr__(self, "road", VehicleRoad(self.road))
        if self.vehicle.kind != "full" and self.road.side != "both":
            # (tracks is read as the one track there: every left/right rule gives it.)
            raise ParameterError(f"VehicleRoad `side` = {self.road.side!r} puts the road under one side of a full "
                                 f"car; a {self.vehicle.kind} car runs on one track: give side='both'")
        if self.x0 is not None:
            nx = 2 * (self.vehicle.n_body + self.vehicle.n_corners)
            x0 = np.asarray(self.x0, dtype=float)
            if x0.shape != (nx,) or not np.all(np.isfinite(x0)):
                raise ParameterError(f"`x0` must be {nx} finite numbers [q, s, dq, ds] (got shape {x0.shape})")
            object.__setattr__(self, "x0", tuple(x0.tolist()))

    @property
    def keeps_passive_damping(self) -> bool:
        return self.passive_damping or self.controller.is_passive

    @property
    def design_vehicle(self) -> VehicleModel:
        """The vehicle the laws are designed with: ``model_vehicle``, else the plant."""
        return self.vehicle if self.model_vehicle is None else self.model_vehicle

    def design_damper(self, i: int) -> SigmoidDamper:
        """Corner ``i``'s damper model: ``model_damper``, else the design vehicle's."""
        return self.design_vehicle.corners[i].damper if self.model_damper is None else self.model_damper


@dataclass
class VehicleBatch:
    """Packed arrays of a batch (scenario on the first axis)."""

    n: int
    kind: str
    nb: int
    nc: int
    T: np.ndarray           # (n, nc, nb)
    mass: np.ndarray        # (n, nb)
    cp: np.ndarray          # (n, nc, N_CP)
    pd: np.ndarray          # (n, nc, 8) the plant's dampers
    pdm: np.ndarray         # (n, nc, 8) the laws' damper models (inverse model, observer)
    pc: np.ndarray          # (n, nc, len(PLANT_FIELDS)) plant vector per corner
    static_load: np.ndarray  # (n, nc) static tyre load [N]
    partner: np.ndarray     # (nc,) int64
    lkind: np.ndarray       # (n, nc) int64
    params: np.ndarray      # (n, nc, P) law parameters, P the longest vector of the batch
    window: np.ndarray      # (n, nc) int64
    oc: np.ndarray          # (n, nc) float 0/1
    ud: np.ndarray
    ideal: np.ndarray
    delay_steps: np.ndarray  # (n, nc) int64
    gain_rise: np.ndarray   # (n, nc)
    gain_fall: np.ndarray
    x0: np.ndarray          # (n, nx)
    cmd_len: int
    hist_len: int
    limits: np.ndarray      # (nx,)
    preview_samples: np.ndarray  # (n, nc) int64 window look-ahead [controller samples], -1: no window
    preview_covers: np.ndarray   # (n, nc) bool: the window reaches past the corner's delay
    wheelbase_delay_s: np.ndarray  # (n,) exact L / v
    wheelbase_delay_samples: np.ndarray  # (n,) int
    profile: np.ndarray = None  # (n, nc, n_control) open-loop currents [A] ((1, 1, 1) zeros when none)
    python_laws: dict = field(default_factory=dict)  # (s, i) -> a plain-Python law (numpy engine)
    delay_tv: np.ndarray = None  # (n_control or 1, n) int64 delay [plant steps] of each sample, -1: the corner's own
    force_reading: np.ndarray = None  # (n, nc) float 0/1: the corner's delay acts on the force (Eq. 3 literally)
    force_len: int = 1      # length of the per-step ring of |F| (force reading)
    seat: np.ndarray = None  # (n, NB_MAX) seat vertical acceleration per body acceleration (comfort.seat_acceleration)
    wk: np.ndarray = None    # (6 WK_SECTIONS,) Wk sos at the plant rate (running.weighting_sections)
    we: np.ndarray = None    # (6 WK_SECTIONS,) We sos at the plant rate, padded to WK_SECTIONS sections
    has_wk: bool = False     # the plant rate is above 200 Hz: the weighted metrics are defined
    settle_start: np.ndarray = None  # (n,) float first plant step of the excitation (settling states)
    rel_band: float = 0.05   # the settling band (mrsuspension.simulate.engine.SETTLING_REL_BAND)
    settling: bool = True    # track the settling states (mrsuspension.simulate.running.tracks_settling)

    @property
    def nx(self) -> int:
        return 2 * (self.nb + self.nc)


def pack_vehicles(scenarios: Sequence[VehicleScenario], grid) -> VehicleBatch:
    """Pack scenarios into engine arrays (all of one vehicle kind)."""
    scenarios = batch(scenarios, VehicleScenario)
    n = len(scenarios)
    kind = scenarios[0].vehicle.kind
    if any(sc.vehicle.kind != kind for sc in scenarios):
        raise ParameterError("all scenarios of a vehicle batch must have the same `kind`; run each kind "
                             "as its own batch")
    v0 = scenarios[0].vehicle
    nb, nc = v0.n_body, v0.n_corners
    nx = 2 * (nb + nc)
    T = np.empty((n, nc, nb))
    mass = np.empty((n, nb))
    cp = np.empty((n, nc, N_CP))
    pd = np.empty((n, nc, 8))
    pdm = np.empty((n, nc, 8))
    pc = np.empty((n, nc, len(PLANT_FIELDS)))
    lkind = np.zeros((n, nc), dtype=np.int64)
    params = np.zeros((n, nc, laws.P_MAX))
    window = np.zeros((n, nc), dtype=np.int64)
    oc = np.zeros((n, nc))
    ud = np.zeros((n, nc))
    ideal = np.zeros((n, nc))
    delay = np.zeros((n, nc), dtype=np.int64)
    force = np.zeros((n, nc))
    gr = np.ones((n, nc))
    gf = np.ones((n, nc))
    x0 = np.zeros((n, nx))
    prev = np.full((n, nc), -1, dtype=np.int64)
    covers = np.ones((n, nc), dtype=bool)
    wb_s = np.zeros(n)
    wb_d = np.zeros(n, dtype=np.int64)
    max_delay = 0.0
    used = 1
    profiles: dict = {}
    python_laws: dict = {}
    packs: dict = {}          # each law designed once per batch (simulate.scenario.packed_law)
    tv: dict = {}
    ds = 0.5 * grid.dt
    plants: dict = {}         # each vehicle's rows computed once per batch (_vehicle_rows)
    designs: dict = {}        # ... and each design vehicle's corner quarter cars
    for s, sc in enumerate(scenarios):
        veh = sc.vehicle
        keep = sc.keeps_passive_damping
        rows = _cached(plants, (_model_key(veh), keep), lambda: _vehicle_rows(veh, keep))
        T[s], mass[s], cp[s], pd[s], pc[s] = rows[:5]
        max_delay = max(max_delay, rows[5])
        c_delay = [c.actuator.delay for c in veh.corners]
        for i in range(nc):
            pdm[s, i] = sc.design_damper(i).plant_array()
        if sc.delay_profile is not None:
            tv[s] = delay_profile_steps(sc.delay_profile, grid)
            # The profile replaces every corner's delay: a window covers it when it
            # reaches past the profile's longest delay over the run.
            c_delay = [float(np.max(sc.delay_profile[:grid.n_control]))] * len(veh.corners)
        ctrl = sc.controller
        if isinstance(ctrl, ModalSkyhook):
            G = ctrl.distribution(sc.design_vehicle)
            lkind[s] = KIND_MODAL
            params[s, :, :nb] = G
            used = max(used, nb)
            ud[s] = 1.0
            for i, c in enumerate(veh.corners):
                force[s, i], delay[s, i], gr[s, i], gf[s, i] = corner_actuator(c.actuator, grid)
            if sc.ideal_actuator:
                ideal[s] = 1.0
        else:
            qcars = _cached(designs, (_model_key(sc.design_vehicle), keep),
                            lambda: corner_quarter_cars(sc.design_vehicle, passive_damping=keep))
            for i, (c, cc) in enumerate(zip(veh.corners, ctrl.corner_controllers(veh))):
                cpk = pack_corner(packs, cc, qcars[i], sc.design_damper(i), c.actuator, grid,
                                  ideal_actuator=sc.ideal_actuator, scenario=s)
                packed = cpk.packed
                if packed.kind == laws.KIND_PYTHON:
                    python_laws[s, i] = packed.python_law
                if cpk.profile is not None:
                    profiles[s, i] = cpk.profile
                lkind[s, i] = packed.kind
                params[s, i, : packed.params.size] = packed.params
                used = max(used, packed.params.size)
                window[s, i] = packed.window
                oc[s, i] = float(packed.outputs_current)
                ud[s, i] = float(packed.uses_damper)
                ideal[s, i] = float(cpk.ideal)
                delay[s, i] = cpk.delay_steps
                force[s, i] = float(cpk.force_reading)
                gr[s, i], gf[s, i] = cpk.gain_rise, cpk.gain_fall
        if sc.x0 is not None:
            x0[s] = sc.x0
        # (The quarter car: no wheelbase, d = 0; its one corner is a front corner, so a
        # preview sensor's window reaches lookahead_s ahead, as on mrsuspension.simulate.)
        d, exact = sc.road.wheelbase_delay_samples(veh.wheelbase, ds)
        wb_s[s], wb_d[s] = exact, d
        if sc.preview_sensor is not None:
            sensor_look, _, _ = sc.preview_sensor.samples(grid.control_dt)
            wb = int(math.floor(exact / grid.control_dt + 1e-9))
            for i, front in enumerate(veh.is_front()):
                prev[s, i] = sensor_look if front else sensor_look + wb
                covers[s, i] = prev[s, i] * grid.control_dt >= c_delay[i] - 1e-12
        if sc.preview:
            # The rear law's window reaches the points its wheel meets within L / v
            # (whole controller samples): the front wheel has passed them.
            look = int(math.floor(exact / grid.control_dt + 1e-9))
            for i, front in enumerate(veh.is_front()):
                if not front and look >= 1:
                    prev[s, i] = look
                    covers[s, i] = look * grid.control_dt >= c_delay[i] - 1e-12
                elif not front:
                    covers[s, i] = False
    seat = np.zeros((n, NB_MAX))
    for s, sc in enumerate(scenarios):
        seat[s, :nb] = seat_geometry(sc.vehicle.seat_position, sc.vehicle.body_dofs)
    wk, has_wk = running.weighting_sections(1.0 / grid.dt, "wk")
    we, _ = running.weighting_sections(1.0 / grid.dt, "we")
    starts = [sc.road.start for sc in scenarios]
    limits = np.empty(nx)
    limits[:nb] = _LIMIT_POS
    limits[1:nb] = _LIMIT_ANGLE
    limits[nb:nb + nc] = _LIMIT_POS
    limits[nb + nc:] = _LIMIT_VEL
    return VehicleBatch(
        n=n, kind=kind, nb=nb, nc=nc, T=T, mass=mass, cp=cp, pd=pd, pdm=pdm, pc=pc,
        static_load=pc[:, :, PLANT_FIELDS.index("static_tire_load")].copy(),
        partner=v0.partners().astype(np.int64), lkind=lkind,
        params=np.ascontiguousarray(params[:, :, :used]), window=window, oc=oc, ud=ud,
        ideal=ideal, delay_steps=delay, gain_rise=gr, gain_fall=gf, x0=x0,
        cmd_len=int(math.ceil(max_delay / grid.control_dt)) + 2, hist_len=int(window.max()) + 1,
        limits=limits, preview_samples=prev, preview_covers=covers, wheelbase_delay_s=wb_s,
        wheelbase_delay_samples=wb_d, profile=_profiles(profiles, n, nc, grid.n_control),
        delay_tv=_delay_rows(tv, n, grid.n_control), python_laws=python_laws, force_reading=force,
        force_len=int(math.ceil(max_delay / grid.dt)) + 2 if force.any() else 1, seat=seat, wk=wk, we=we,
        has_wk=has_wk, settle_start=running.excitation_step(starts, grid.dt), rel_band=SETTLING_REL_BAND,
        settling=running.tracks_settling(sc.road for sc in scenarios))


def _model_key(vehicle):
    """A key under which equal vehicles share their packed rows: the exact repr of a
    :class:`.params.VehicleModel` (floats written exactly, -0.0 apart from 0.0), else the
    object itself (its identity)."""
    if type(vehicle) is VehicleModel:
        return repr(vehicle)
    return ("id", id(vehicle))


def _cached(cache: dict, key, make):
    if key not in cache:
        cache[key] = make()
    return cache[key]


def _vehicle_rows(veh, keep: bool) -> tuple:
    """One vehicle's rows of the batch arrays (corner map, body inertia, cp, pd, plant
    vectors) and its longest actuator delay."""
    nc = veh.n_corners
    arb = veh.corner_anti_roll()
    cp = np.empty((nc, N_CP))
    pd = np.empty((nc, 8))
    max_delay = 0.0
    for i, c in enumerate(veh.corners):
        cp[i] = (c.unsprung_mass, c.spring_stiffness, c.passive_damping if keep else 0.0, c.tire_stiffness, arb[i])
        pd[i] = c.damper.plant_array()      # f0 at rest as the quarter car reads it
        max_delay = max(max_delay, c.actuator.max_delay)
    return (veh.corner_map(), veh.body_inertia, cp, pd, corner_plant_arrays(veh), max_delay)


def _delay_rows(tv: dict, n: int, n_control: int) -> np.ndarray:
    out = np.full((n_control if tv else 1, n), -1, dtype=np.int64)
    for s, steps in tv.items():
        out[:, s] = steps
    return out


def _profiles(profiles: dict, n: int, nc: int, n_control: int) -> np.ndarray:
    if not profiles:
        return np.zeros((1, 1, 1))
    out = np.zeros((n, nc, n_control))
    for (s, i), prof in profiles.items():
        out[s, i] = prof
    return out


@dataclass
class VehicleState:
    """What the steppers carry between chunks (scenario on the first axis)."""

    x: np.ndarray          # (n, nx)
    cs: np.ndarray         # (n, nc, S_MAX + 2 preview width)
    cmd_buf: np.ndarray    # (n, nc, cmd_len)
    hist_buf: np.ndarray   # (n, nc, hist_len)
    io: np.ndarray         # (n, 3, nc): applied, command, desired
    force_buf: np.ndarray  # (n, nc, force_len): |F| per plant step (force reading)
    alive: np.ndarray      # (n,)
    diverged_at: np.ndarray  # (n,)
    acc: np.ndarray        # (n, N_ACC)
    preview: "CornerPreview"  # the rear corners' windows (wheelbase preview)
    py_memory: dict = field(default_factory=dict)  # (s, i) -> the dict a plain-Python law keeps its state in
    road: "VehicleRoadPlan" = None  # which roads are fed (Z rows), which the stepper steps itself
    road_z: np.ndarray = None     # (n, 2) each side's front height at the next step (the stepper's roads)
    road_ring: np.ndarray = None  # (n, 2, R) each side's past front heights, road step q at q % R


@dataclass(frozen=True)
class VehicleRoadPlan:
    """Roads the driver feeds (rows of ``Z``) and roads the stepper steps itself.

    A stepper with ``steps_filtered_roads`` (the compiled kernel) steps the
    tracks of every filtered-noise road itself (:meth:`.roads.VehicleRoad.ou_tracks`:
    the same counter-based draws and recurrence as the road streams,
    :func:`mrsuspension.counter_rng.ou_plant_step`), the rear wheels reading
    the ring of their side's front heights ``delay`` road steps back (before
    that the front track's first height); the driver feeds the others. The
    numpy reference is fed every road (:class:`.roads.TrackFeeder`), which
    gives the same heights.
    """

    zrow: np.ndarray       # (n,) int64 row of Z of a fed scenario (0 for the stepper's own roads)
    own: np.ndarray        # (n,) 1.0 where the stepper steps the tracks
    copy: np.ndarray       # (n,) 1.0: the right track is the left one (identical tracks)
    mute: np.ndarray       # (n, 2) 1.0 where a side is flat (one-sided excitation)
    phi: np.ndarray        # (n, 2) each side's recurrence z_{j+1} = phi z_j + sigma e_j
    sigma: np.ndarray      # (n, 2)
    base: np.ndarray       # (n, 2) uint64 stream bases
    z0: np.ndarray         # (n, 2) the first heights (what a rear wheel sees before the start)
    delay: np.ndarray      # (n,) int64 rear delay d [road steps]
    corner_side: np.ndarray  # (nc,) int64 side of each corner's track (.roads.CORNER_TRACKS)
    corner_rear: np.ndarray  # (nc,) int64 1: the corner runs on its side's track delayed by d
    fed: tuple             # indices of the fed scenarios
    ring_len: int          # R, >= max(delay) + 3: the ring holds road steps 2k - d .. 2k + 2

    @property
    def n_fed(self) -> int:
        return len(self.fed)


def _road_plan(scenarios, b: "VehicleBatch", ds: float, in_stepper: bool) -> VehicleRoadPlan:
    """Which scenarios' tracks the stepper steps (``in_stepper``: it can) and their recurrences."""
    n = len(scenarios)
    zrow = np.zeros(n, dtype=np.int64)
    own, copy = np.zeros(n), np.zeros(n)
    mute, phi, sigma, z0 = (np.zeros((n, 2)) for _ in range(4))
    base = np.zeros((n, 2), dtype=np.uint64)
    delay = np.zeros(n, dtype=np.int64)
    fed = []
    for s, sc in enumerate(scenarios):
        tracks = sc.road.ou_tracks(b.kind, ds) if in_stepper else None
        if tracks is None:
            zrow[s] = len(fed)
            fed.append(s)
            continue
        v = sc.vehicle
        delay[s] = sc.road.rear_delay(b.kind, v.wheelbase, ds)[0]
        own[s], copy[s] = 1.0, float(tracks.copy)
        for k, ou in enumerate(tracks.sides):
            phi[s, k], sigma[s, k], base[s, k], z0[s, k] = ou.phi, ou.sigma, ou.base, ou.z0
            mute[s, k] = float(tracks.mute[k])
    layout = CORNER_TRACKS[b.nc]
    return VehicleRoadPlan(zrow=zrow, own=own, copy=copy, mute=mute, phi=phi, sigma=sigma, base=base, z0=z0,
                           delay=delay, corner_side=np.array([c[0] for c in layout], dtype=np.int64),
                           corner_rear=np.array([int(c[1]) for c in layout], dtype=np.int64),
                           fed=tuple(fed), ring_len=int(delay.max(initial=0)) + 3)


@dataclass(frozen=True)
class CornerPreview:
    """Each corner's preview track (scenario, corner first): see
    :class:`mrsuspension.simulate.engine.PreviewPlan`, per corner."""

    heights: np.ndarray    # (n, nc, J)
    good: np.ndarray       # (n, nc, J)
    look: np.ndarray       # (n, nc) int64, -1: no window
    lat: np.ndarray        # (n, nc) int64
    ts: np.ndarray         # (n, nc) int64
    width: int
    source: np.ndarray = None  # (n, nc) int64: the front corner whose observer fills the track, -1: given
    tf: np.ndarray = None      # (n, nc, TF_LEN): an estimated track's reconstruction (estimation.sample.track_point)


def corner_preview(scenarios, b: VehicleBatch, grid, estimated: bool = False, crossovers=None) -> CornerPreview:
    """Each corner's window (look-ahead ``b.preview_samples`` on the controller grid).

    Wheelbase preview: the road under each rear wheel over the next L / v, which
    the front wheel on its side has already passed. Without sensors it is the
    true front road, as a noise-free source (a simulation idealisation); with
    sensors in the loop (``estimated``) it is the front corner's observer's road
    estimate of each sample, one controller sample late, written by the engine
    as the run goes (``source``), reconstructed with the front observer's
    ``track_crossover`` (``crossovers``, one per row ``s * nc + i``;
    :func:`mrsuspension.estimation.sample.track_point`). A preview sensor: its
    scans, on every corner."""
    from ..preview_sensor import PreviewSensor, PreviewTrack, preview_track, read_ahead, road_seed, stack_tracks
    n, nc = b.n, b.nc
    tracks = {}
    source = np.full((n, nc), -1, dtype=np.int64)
    tf = np.zeros((n, nc, TF_LEN))
    for s, sc in enumerate(scenarios):
        if not (b.preview_samples[s] >= 0).any():
            continue
        if estimated and sc.preview:
            n_front = int(sc.vehicle.is_front().sum())
            for i in np.flatnonzero(b.preview_samples[s] >= 0):
                source[s, i] = int(i) - n_front          # the front corner on the rear corner's side
                tf[s, i] = track_settings(crossovers[s * nc + source[s, i]], grid.control_dt)
                tracks[s, int(i)] = PreviewTrack(np.zeros(grid.n_control), np.zeros(grid.n_control),
                                                 int(b.preview_samples[s, i]), 1, 1)
            continue
        v = sc.vehicle
        feeder = TrackFeeder(sc.road, v.kind, v.wheelbase, v.track_width, 0.5 * grid.dt)
        roads = feeder.next(2 * grid.n_steps + 1)
        stride = 2 * grid.substeps
        n_record = roads[:, ::stride].shape[1]
        # The tracks a look-ahead past the record, for the last scans (preview_sensor.read_ahead).
        ahead = read_ahead(feeder, stride * int(b.preview_samples[s].max()))
        roads = np.concatenate([roads, ahead.reshape(roads.shape[0], -1)], axis=1)
        sensor = sc.preview_sensor
        seed = road_seed(sc.road.base)
        for i in np.flatnonzero(b.preview_samples[s] >= 0):
            look = int(b.preview_samples[s, i]) * grid.control_dt
            # The wheelbase window is a noise-free sensor of the corner's own road; the
            # front sensor's scans reach a rear corner's window L / v later (same seed:
            # the same scans of the same road points).
            src = (PreviewSensor(lookahead_s=look, sample_time_s=grid.control_dt) if sensor is None
                   else replace(sensor, lookahead_s=look))
            tracks[s, int(i)] = preview_track(roads[i, ::stride], grid.control_dt, src, seed, n_samples=n_record)
    return CornerPreview(*stack_tracks(tracks, (n, nc)), source=source, tf=tf)


def _new_state(b: VehicleBatch, preview: CornerPreview | None = None,
               road: VehicleRoadPlan | None = None) -> VehicleState:
    n, nc = b.n, b.nc
    if road is None:  # every road fed, row s of Z (tests and benchmarks that call a stepper directly)
        road = _road_plan([None] * n, b, 1.0, False)
    # Each side's stream starts at its first height; the ring holds it as road step 0.
    road_ring = np.zeros((n, 2, road.ring_len))
    road_ring[:, :, 0] = road.z0
    if preview is None:
        preview = CornerPreview(np.zeros((n, nc, 1)), np.zeros((n, nc, 1)), np.full((n, nc), -1, dtype=np.int64),
                                np.zeros((n, nc), dtype=np.int64), np.ones((n, nc), dtype=np.int64), 0,
                                np.full((n, nc), -1, dtype=np.int64), np.zeros((n, nc, TF_LEN)))
    return VehicleState(preview=preview, x=b.x0.copy(), cs=np.zeros((n, nc, laws.S_MAX + 2 * preview.width)), cmd_buf=np.zeros((n, nc, b.cmd_len)),
                        hist_buf=np.zeros((n, nc, b.hist_len)), io=np.zeros((n, 3, nc)),
                        force_buf=np.zeros((n, nc, b.force_len)), alive=np.ones(n),
                        diverged_at=np.full(n, np.nan), acc=np.zeros((n, N_ACC)), road=road,
                        road_z=road.z0.copy(), road_ring=road_ring)


def step_chunk_numpy(k0: int, k1: int, n_steps: int, Z: np.ndarray, grid, metrics_start_step: int,
                     b: VehicleBatch, st: VehicleState, rec, sensing=None) -> None:
    """Advance plant steps k0 .. k1-1 (recording step k1-1 = n_steps without stepping).

    ``Z`` (n, 2 nc, 2 (k1 - k0) + 1): plant road per corner, then the road each
    corner's law reads, at half steps from t = k0 dt. ``rec`` is None or a
    tuple (rec_x (n, n_rec, nx), rec_b (n, n_rec, nb), rec_c (n, n_rec, N_CH, nc)).
    ``sensing`` (a :class:`mrsuspension.sensing.closed_loop.SensingHook` with one
    row per corner, row ``s * nc + i``): each corner's law reads its observer's
    estimates, the fallback's command replaces its own in the degraded mode.
    """
    n, nb, nc = b.n, b.nb, b.nc
    if st.road.n_fed != n:
        raise ParameterError("`st.road` has roads for the stepper to step; the numpy vehicle stepper is fed "
                             "every road (a plan built with in_stepper=False)")
    nv = nb + nc
    use_compiled_ufunc(n * (k1 - k0))   # the damper's tanh in one pass per call on long chunks
    nx = 2 * nv
    cols = np.arange(n)
    h = grid.dt
    sub = grid.substeps
    X = np.ascontiguousarray(st.x.T)                     # (nx, n)
    T = np.transpose(b.T, (1, 2, 0))                     # (nc, nb, n)
    mass = b.mass.T
    cp = np.transpose(b.cp, (1, 2, 0))
    pd = np.transpose(b.pd, (1, 2, 0))                   # (nc, 8, n)
    pdm = np.transpose(b.pdm, (1, 2, 0))                 # (nc, 8, n) the laws' damper models
    pc = np.transpose(b.pc, (1, 2, 0))                   # (nc, len(PLANT_FIELDS), n)
    static_row = PLANT_FIELDS.index("static_tire_load")
    ud, ideal, oc = b.ud.T, b.ideal.T, b.oc.T
    applied = np.ascontiguousarray(st.io[:, 0, :].T)     # (nc, n)
    fr = b.force_reading.T                               # (nc, n)
    any_force = bool(fr.any())
    fd = np.zeros((nc, n))                               # delayed |F| (read under the force reading only)
    w = np.empty((5, nx, n))
    u = np.empty((nc, n))
    fs = np.empty((nc, n))
    f1 = np.empty((nc, n))
    xn = np.empty((nx, n))
    # Per corner: the rows of the modal law (it reads the body's state) and the other
    # laws' groups (simulate.engine.law_outputs, the quarter car's law step).
    modal = [np.flatnonzero(b.lkind[:, i] == KIND_MODAL) for i in range(nc)]
    groups = []
    for i in range(nc):
        params_i = b.params[:, i, :].T
        groups.append([g for g in law_groups(b.lkind[:, i], params_i) if g[0] != KIND_MODAL])
    a = st.acc
    for k in range(k0, k1):
        local = 2 * (k - k0)
        zr0 = Z[:, :nc, local].T
        if k % sub == 0:
            j = k // sub
            if sensing is not None:
                est = _sensed_sample(sensing, st, b, j)
            if st.preview.width:
                _write_windows(st, j)
            for i in range(nc):
                if sensing is None:
                    xi = corner_state(X, T, nb, nc, i)
                    zl = Z[:, nc + i, local]
                else:
                    xi = tuple(np.ascontiguousarray(est[:, i, c]) for c in range(4))
                    zl = np.ascontiguousarray(est[:, i, 4])
                back = j - b.window[:, i]
                u_old = np.where((b.window[:, i] > 0) & (back >= 0),
                                 st.hist_buf[cols, i, back % b.hist_len], 0.0)
                y = np.empty(n)
                if modal[i].size:
                    y[modal[i]] = modal_law(b.params[modal[i], i, :].T, X[:, modal[i]], nb, nv)
                y = law_outputs(groups[i], st.cs[:, i, :].T, np.stack(xi), zl, u_old, j, k * h,
                                profile=lambda j_, c, i=i: b.profile[c, i, j_],
                                python_law=lambda s_, i=i: b.python_laws[int(s_), i],
                                memory=lambda s_, i=i: st.py_memory.setdefault((int(s_), i), {}),
                                imax=b.pdm[:, i, 7], outputs_current=b.oc[:, i], where=f" (corner {i})", out=y)
                st.hist_buf[:, i, j % b.hist_len] = y
                cmd = qphysics.command_from_law(y, xi, pdm[i], oc[i], ideal[i])
                if sensing is not None:
                    cmd = sensing.command(cmd, np.arange(n) * nc + i)
                st.cmd_buf[:, i, j % b.cmd_len] = cmd
                st.io[:, 1, i] = cmd
                st.io[:, 2, i] = qphysics.desired_force(y, xi, pdm[i], oc[i])
        row = b.delay_tv[min(k // sub, b.delay_tv.shape[0] - 1)]
        for i in range(nc):
            d = np.where(row >= 0, row, b.delay_steps[:, i])
            applied[i], f_i = actuator_step(k, sub, d, fr[i], st.cmd_buf[:, i, :].T, applied[i], b.gain_rise[:, i],
                                            b.gain_fall[:, i], st.force_buf[:, i, :].T,
                                            corner_state(X, T, nb, nc, i) if any_force else None, pd[i],
                                            with_force=any_force)
            if any_force:
                fd[i] = f_i
        stepping = k < n_steps
        if stepping:
            vehicle_rk4(X, h, applied, fd, zr0, Z[:, :nc, local + 1].T, Z[:, :nc, local + 2].T, T, mass, cp, pc,
                        pd, ud, ideal, fr, b.partner, nb, nc, w, u, fs, f1, xn)
        else:
            corner_forces(applied, fd, X, pd, ud, ideal, fr, nb, nc, f1)
            vehicle_rhs(X, f1, zr0, [(Z[:, i, local + 1] - zr0[i]) / (0.5 * h) for i in range(nc)], T, mass,
                        cp, pc, b.partner, nb, nc, fs, w[0])
        if sensing is not None:   # the sensors see each corner's true signals at t_k
            sensing.sense_signals(np.stack([corner_value(w[0], nv, T, nb, i) for i in range(nc)], axis=1).ravel(),
                                  w[0, nv + nb:nv + nb + nc].T.ravel(), X[nb:nb + nc].T.ravel())
        live = st.alive
        # Per corner at t_k: the tyre load with contact (dynamic part), the linear
        # load's margin above the static load (>= 0: airborne) and the stops' force.
        loads, margins, f_stops = [], [], []
        for i in range(nc):
            xi = corner_state(X, T, nb, nc, i)
            load, lin = tire_force(xi, zr0[i], (Z[:, i, local + 1] - zr0[i]) / (0.5 * h), pc[i])
            loads.append(load)
            margins.append(lin - pc[i][static_row])
            f_stops.append(stop_force(xi[1], pc[i]))
        # Every step from k = 0 (the filters' and the settling states, as the quarter
        # car's): the ISO 2631-1 weighted body channels (.layout.WEIGHTED: the seat's
        # vertical acceleration through Wk, pitch and roll through We) and each corner's
        # Wk filter and settling states; the weighted sums of squares from metrics_start_step.
        summing = k >= metrics_start_step
        seat_acc = 0.0
        for jb in range(nb):
            seat_acc += b.seat[:, jb] * w[0, nv + jb]
        for c in range(nb):
            zb = acc_index("weighted_state", c)
            y, z = wk_step(seat_acc if c == 0 else w[0, nv + c], a[:, zb:zb + 2 * WK_SECTIONS].T,
                           b.wk if c == 0 else b.we)
            for r in range(2 * WK_SECTIONS):
                a[:, zb + r] = z[r]
            if summing:
                a[:, acc_index("weighted_sum", c)] += live * y * y
        for i in range(nc):
            ca = corner_value(w[0], nv, T, nb, i)
            defl = X[nb + i]
            td = corner_value(X, 0, T, nb, i) - defl - zr0[i]
            base = acc_index(CORNER_ACC[0], i)
            accumulate_corner(a[:, base:base + len(CORNER_ACC)].T, ca, defl, td, loads[i], margins[i], f_stops[i],
                              k, h, live, summing, wk=b.wk, settling=b.settling, settle_start=b.settle_start,
                              rel_band=b.rel_band, static_load=b.static_load[:, i])
        if summing:
            for jb in range(nb):
                acc_j = w[0, nv + jb]
                a[:, acc_index("body_sq", jb)] += live * acc_j * acc_j
                ib = acc_index("body_peak", jb)
                a[:, ib] = np.maximum(a[:, ib], live * np.abs(acc_j))
            a[:, ACC_COUNT] += live
        if rec is not None and k % grid.record_every == 0:
            r = k // grid.record_every
            rec_x, rec_b, rec_c = rec
            rec_x[:, r] = X.T
            rec_b[:, r] = w[0, nv:nv + nb].T
            for i in range(nc):
                rec_c[:, r, 0, i] = corner_value(w[0], nv, T, nb, i)
                rec_c[:, r, 1, i] = loads[i]
                rec_c[:, r, 2, i] = zr0[i]
                rec_c[:, r, 3, i] = st.io[:, 2, i]
                rec_c[:, r, 4, i] = st.io[:, 1, i]
                rec_c[:, r, 5, i] = applied[i]
                rec_c[:, r, 6, i] = f1[i]
        if stepping:
            X = divergence_step(xn, X, b.limits, st.alive, st.diverged_at, (k + 1) * h)
    st.x = np.ascontiguousarray(X.T)
    st.io[:, 0, :] = applied.T


def _sensed_sample(hook, st: VehicleState, b: VehicleBatch, j: int) -> np.ndarray:
    """Every corner's observer at controller sample ``j`` (its command of one delay
    ago from the corner's ring) and the estimated wheelbase tracks' point ``j``;
    returns what the laws read (n, nc, OS_LEN): the estimates, with the body
    velocity of :func:`mrsuspension.estimation.sample.body_velocity`."""
    n, nc = b.n, b.nc
    jd = j - 1 - hook.sp[:, SP_DELAY].astype(np.int64).reshape(n, nc)
    ring = st.cmd_buf[np.arange(n)[:, None], np.arange(nc)[None, :], jd % b.cmd_len]
    hook.estimate_rows(j, np.where(jd >= 0, ring, 0.0).ravel())
    for r in range(n * nc):
        body_velocity(hook.bv[r], j, hook.op[r], hook.os[r], hook.fs[r], hook.meas[r], hook.ss[r, SS_U])
    if j < hook.bv_rec.shape[0]:
        hook.bv_rec[j] = hook.bv[:, BV_V]
    est = hook.os.reshape(n, nc, -1).copy()
    est[:, :, 2] = hook.bv[:, BV_V].reshape(n, nc)
    pv = st.preview
    for s, i in zip(*np.nonzero(pv.source >= 0)):
        f = s * nc + pv.source[s, i]
        track_point(pv.heights[s, i], pv.good[s, i], j, hook.op[f], hook.os[f], hook.fs[f], hook.meas[f],
                    hook.ss[f, SS_U], pv.tf[s, i])
    return est


def _write_windows(st: VehicleState, j: int) -> None:
    """Every previewing corner's window of sample ``j`` into its law's state (the
    compiled writer of the kernel, :func:`mrsuspension.control.preview.write_window`)."""
    from ..simulate.engine import window_writer
    write = window_writer()
    pv = st.preview
    for s, i in zip(*np.nonzero(pv.look >= 0)):
        write(st.cs[s, i], PREVIEW_AT, j, pv.heights[s, i], pv.good[s, i], int(pv.look[s, i]),
              int(pv.lat[s, i]), int(pv.ts[s, i]))


class _Feeders:
    """The fed scenarios' tracks (:class:`.roads.TrackFeeder`), chunk after chunk: row r of
    ``Z`` is scenario ``fed[r]`` (``fed`` default: every scenario)."""

    def __init__(self, scenarios, b: VehicleBatch, ds: float, fed=None):
        self._f = []
        for s in range(len(scenarios)) if fed is None else fed:
            sc = scenarios[s]
            v = sc.vehicle
            self._f.append(TrackFeeder(sc.road, v.kind, v.wheelbase, v.track_width, ds))
        self.n_tracks = 2 * b.nc
        self._last = np.stack([f.next(1)[:, 0] for f in self._f]) if self._f else None

    def chunk(self, m: int) -> np.ndarray:
        """(n_fed, 2 nc, m + 1) heights: the last sample of the previous chunk, then m
        new ones (one zero sample of one row when no road is fed)."""
        if not self._f:
            return np.zeros((1, self.n_tracks, 1))
        Z = np.empty((len(self._f), self.n_tracks, m + 1))
        Z[:, :, 0] = self._last
        for s, f in enumerate(self._f):
            Z[s, :, 1:] = f.next(m)
        bad = ~np.isfinite(Z).all(axis=(1, 2))
        if bad.any():
            raise ParameterError(f"road of scenario {int(np.flatnonzero(bad)[0])} produced non-finite heights")
        self._last = Z[:, :, -1].copy()
        return Z


def run_vehicles(scenarios: VehicleScenario | Sequence[VehicleScenario], *, t_end: float = 3.0,
                 dt: float = 1e-4, control_dt: float = 1e-3, record_every: int = 1, record: bool = True,
                 metrics_start: float = 0.0, engine: str = "auto",
                 progress: Callable[[float], None] | None = None, sensors=None, observer=None,
                 record_sensing: bool = False, faults=None, kernel_roads: bool = True):
    """Simulate a batch of vehicle scenarios on one fixed grid.

    Parameters
    ----------
    scenarios : VehicleScenario or sequence of them (one vehicle kind per batch)
    t_end, dt, control_dt, record_every, record, metrics_start, progress
        As for :func:`mrsuspension.simulate.simulate`.
    engine : {"auto", "numpy", "numba"}
        The numpy reference (:func:`step_chunk_numpy`) or the compiled kernel
        (:func:`.kernel.step_chunk_numba`); same elementwise physics. "auto"
        (the default; "numpy" before 2026-12-18, about 3 ms per plant step of
        a full car): the kernel, or numpy when a corner runs a plain-Python law
        (:class:`mrsuspension.control.PythonLaw`, numpy only) and for a short
        batch with a user-registered law (:func:`auto_engine`).
    sensors : SensorSet, optional
        Sensors and an observer in the loop at every corner, as the quarter
        car's :func:`mrsuspension.sensing.closed_loop.simulate_sensed`: each
        corner has its body and wheel accelerometers and stroke sensor (its own
        noise stream) and a Kalman observer designed on the corner's quarter car
        (``observer``, default :class:`~mrsuspension.sensing.KalmanObserver`,
        on a half or full car with ``body_acc_model_std`` =
        :data:`VEHICLE_BODY_ACC_MODEL_STD` and ``body_velocity_crossover`` =
        :data:`VEHICLE_BODY_VELOCITY_CROSSOVER_HZ`; with the road class and speed
        of an ISO road); each corner's law reads its estimates (the body velocity
        through :func:`mrsuspension.estimation.sample.body_velocity`) and, in
        the degraded mode, its fallback commands. With ``preview`` the rear
        corners' wheelbase window is the front corner's road reconstructed from
        its observer and wheel accelerometer
        (:func:`mrsuspension.estimation.sample.track_point`). ``record_sensing`` keeps readings, estimates and modes
        (:attr:`VehicleResult.sensing`); ``faults`` one FaultSchedule or None
        per scenario (every corner), default the sensors' ``[faults]``.
    kernel_roads : bool
        With the compiled kernel, step the tracks of the filtered-noise roads
        inside it (default; the same heights as the fed tracks, bit for bit:
        :class:`VehicleRoadPlan`); False feeds every road from Python
        (:class:`.roads.TrackFeeder`), the path of the other roads.

    A batch of quarter cars (``kind = "quarter"``) runs on the quarter car's engine (:mod:`.quarter`:
    :func:`mrsuspension.simulate.simulate`, with ``sensors``
    :func:`mrsuspension.sensing.closed_loop.simulate_sensed`, whose
    ``engine="auto"`` rule it follows and whose kernel steps its roads;
    ``kernel_roads`` has no effect there): the same code and numbers as the
    quarter car's front door, after the same checks as any vehicle batch.

    Returns
    -------
    VehicleResult
    """
    from .result import build_result
    scenarios = run_arguments(scenarios, VehicleScenario, record=record, record_every=record_every,
                              progress=progress, record_sensing=record_sensing, kernel_roads=kernel_roads)
    if record_sensing and sensors is None:
        raise ParameterError("`record_sensing` keeps the sensors' readings and estimates: give `sensors` "
                             "(a SensorSet), or leave it False")
    try:
        grid = make_grid(t_end, dt, control_dt, record_every)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    if not np.isfinite(metrics_start) or metrics_start < 0:
        raise ParameterError(f"`metrics_start` must be a non-negative time in s (got {metrics_start!r})")
    if engine not in ("numpy", "numba", "auto"):
        raise ParameterError(f"`engine` must be 'numpy', 'numba' or 'auto' (got {engine!r})")
    b = pack_vehicles(scenarios, grid)
    if record:    # states, body and corner channels, before the run allocates them
        check_record_memory(8.0 * grid.n_record * b.n * (b.nx + b.nb + N_CH * b.nc), b.n, grid.n_record)
    from .quarter import routes_to_quarter_engine, run_quarter_kind
    if routes_to_quarter_engine(scenarios):     # the quarter car's own engine (.quarter)
        return run_quarter_kind(scenarios, b, t_end=t_end, dt=dt, control_dt=control_dt,
                                record_every=record_every, record=record, metrics_start=metrics_start,
                                engine=engine, progress=progress, sensors=sensors, observer=observer,
                                record_sensing=record_sensing, faults=faults)
    if engine == "auto":
        engine = auto_engine(b, grid.n_steps)
    if engine == "numpy":
        stepper = step_chunk_numpy
    else:
        from .kernel import step_chunk_numba as stepper
    in_stepper = bool(kernel_roads and getattr(stepper, "steps_filtered_roads", False))
    hook = None if sensors is None else _sensing_hook(scenarios, b, grid, sensors, observer, record_sensing, faults)
    if hook is not None:
        stepper = partial(stepper, sensing=hook)
    crossovers = None if hook is None else [d.settings.track_crossover for d in hook.designs]
    plan = _road_plan(scenarios, b, 0.5 * grid.dt, in_stepper)
    st = _new_state(b, corner_preview(scenarios, b, grid, estimated=hook is not None, crossovers=crossovers),
                    plan)
    rec = None
    if record:
        nr = grid.n_record
        rec = (np.zeros((b.n, nr, b.nx)), np.zeros((b.n, nr, b.nb)), np.zeros((b.n, nr, N_CH, b.nc)))
    feeder = _Feeders(scenarios, b, 0.5 * grid.dt, plan.fed)
    ms = int(np.ceil(metrics_start / grid.dt - 1e-9))
    total = grid.n_steps + 1
    chunk = CHUNK_STEPS if plan.n_fed else LONG_CHUNK_STEPS
    # The next chunk's fed roads are generated in a thread while the stepper runs (the
    # compiled kernel releases the GIL); each stream is still read in order. With every
    # road stepped in the kernel there is no road chunk and no thread.
    drive(chunk_bounds(total, chunk), feeder.chunk,
          lambda k0, k1, Z: stepper(k0, k1, grid.n_steps, Z, grid, ms, b, st, rec),
          prefetch=bool(plan.n_fed), progress=progress)
    return build_result(scenarios, grid, b, st, rec, engine if hook is None else f"{engine}+sensing", hook, ms)


def auto_engine(b: VehicleBatch, n_steps: int) -> str:
    """The engine ``run_vehicles(engine="auto")`` runs a packed batch on: the quarter
    car's rule (:func:`mrsuspension.simulate.choose_engine`) with the numpy cost of a
    vehicle batch, plant steps x corners x (1 + corner rows / 30)
    (:func:`mrsuspension.simulate.numpy_cost` per corner: a corner step costs about
    one quarter-car step there), and this package's vehicle kernel (loading it from
    the disk cache takes longer than a run within
    :data:`mrsuspension.simulate.AUTO_NUMPY_STEPS`: 0.7 s against 0.3 s for 0.01 s of
    a full car)."""
    from ..simulate import choose_engine, numpy_cost
    return choose_engine(lambda: set(np.unique(b.lkind).tolist()) - {KIND_MODAL}, python_law=bool(b.python_laws),
                         cost=b.nc * numpy_cost(b.n * b.nc, n_steps), kernel_module=f"{__package__}.kernel")


def _sensing_hook(scenarios, b: VehicleBatch, grid, sensors, observer, record: bool, faults):
    """The sensing hook of a vehicle batch: one row per corner (``s * nc + i``), each
    with the corner's quarter car, actuator and the scenario's road."""
    from ..sensing import KalmanObserver, SensorSet
    from ..sensing.closed_loop import SensedCorner, SensingHook
    if not isinstance(sensors, SensorSet):
        raise ParameterError(f"`sensors` must be a SensorSet (got {type(sensors).__name__})")
    sensors.check_sample_time(grid.control_dt)
    for s, sc in enumerate(scenarios):
        if sc.ideal_actuator:
            raise ParameterError("`ideal_actuator` cannot run with sensing: the sensed controller (and its "
                                 "fallback) commands a coil current; use the damper (ideal_actuator=False)")
        if isinstance(sc.controller, ModalSkyhook):
            raise ParameterError(f"scenario {s}: the modal skyhook reads the body's true modal velocities; "
                                 "with `sensors` give a per-corner law (each corner reads its observer)")
    n_sc = len(scenarios)
    faults = (sensors.faults,) * n_sc if faults is None else tuple(faults)
    if len(faults) != n_sc:
        raise ParameterError(f"`faults` must hold one FaultSchedule or None per scenario ({n_sc}; got {len(faults)})")
    rows, row_faults = [], []
    for s, sc in enumerate(scenarios):
        qcars = corner_quarter_cars(sc.design_vehicle, passive_damping=sc.keeps_passive_damping)
        for i, c in enumerate(sc.vehicle.corners):
            rows.append(SensedCorner(qcars[i], c.actuator, sc.road.base, corner=i))
            row_faults.append(faults[s])
    if observer is None:      # (run_vehicles runs a quarter-kind batch on .quarter)
        quarter = b.kind == "quarter"
        observer = KalmanObserver(body_acc_model_std=0.0 if quarter else VEHICLE_BODY_ACC_MODEL_STD,
                                  body_velocity_crossover=None if quarter else VEHICLE_BODY_VELOCITY_CROSSOVER_HZ)
    hook = SensingHook(rows, sensors, observer, record=record, faults=row_faults)
    hook.prepare_rows(b.ud.reshape(-1), b.pdm.reshape(-1, 8), grid)
    hook.bv = np.stack([body_velocity_settings(d.settings.body_velocity_crossover, grid.control_dt)
                        for d in hook.designs])
    hook.bv_rec = np.zeros((hook.meas_rec.shape[0], len(rows)))
    return hook
