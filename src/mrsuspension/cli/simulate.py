"""``mrsuspension simulate``: run a batch of scenarios and print metrics."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ._args import (RECORD_BUDGET, add_budget_args, comma_list, damper_option, delay_file_option, dump_json, load_stops, named, naming, parse_values,  # noqa: F401
                    metric_text as _f, precheck_simulate as precheck, record_plan,
                    progress_line, say_seeds as _say_seeds, simulate_seeds as _seeds)
from ._controllers import (add_controller_args, check_horizon, controller_choices, current_file_limit,
                           check_design_delay_used, check_file_settings_used, warn_unread_preview)
from ..errors import ParameterError

__all__ = ["register", "build_scenarios", "record_plan", "load_stops", "quarter_vehicle", "RECORD_BUDGET"]



def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate scenarios and print their metrics",
                       description="Simulate the quarter car; batch arguments take comma lists or "
                                   "inclusive ranges start:stop:step, and every combination is run "
                                   "as one batch.")
    p.add_argument("--controller", default=None,
                   help="controller name(s), comma separated: " + ", ".join(_names())
                        + " (default passive unless --controller-file is given)")
    p.add_argument("--road", default="bump", help="bump | random (Eq. 22) | eq22 | iso-A..iso-H[:harmonic|:ifft] | zero")
    p.add_argument("--speed", type=float, default=None, help="vehicle speed [m/s] (default: the paper's)")
    p.add_argument("--delay-ms", default="0", help="actuator delay(s) [ms], e.g. 28 or 0:45:5")
    p.add_argument("--delay-file", default=None, metavar="FILE.csv",
                   help="time-varying delay tau(t): a CSV with columns time,delay (units in brackets "
                        "or as a suffix, e.g. 'time [s],delay [ms]' or 'time_s,delay_ms'), held between its samples, from 0 to at least --t-end; "
                        "it replaces the constant delay of the plant (--delay-ms stays the laws' design delay)")
    p.add_argument("--design-delay-ms", default=None,
                   help="controller design delay(s) [ms]; default: equal to the actuator delay")
    p.add_argument("--seeds", default=None,
                   help="road seeds: a count N (seeds 0..N-1), a list a,b,c or a range a:b")
    p.add_argument("--seed", default=None, help="one road seed N (as `bound --seed N`)")
    p.add_argument("--reading", choices=("current", "force"), default="current",
                   help="where the delay acts: the coil current (default) or the force (Eq. 3 literally)")
    p.add_argument("--layout", choices=("parallel", "replace"), default="parallel",
                   help="MR damper beside c_s (Eq. 3, default) or replacing it")
    p.add_argument("--damper", default=None, help="damper parameter file (JSON/TOML from `damper fit`)")
    p.add_argument("--tyre", choices=("linear", "unilateral"), default=None,
                   help="tyre contact: linear (Eq. 3, the tyre also pulls; default) or unilateral "
                        "(the wheel lifts off when the tyre force reaches zero); with --vehicle it "
                        "replaces the file's `tyre` on every corner")
    p.add_argument("--tire-damping", type=float, default=None,
                   help="tyre damping c_t [N s/m] (default 0, as Table 3; with --vehicle: the file's, "
                        "replaced on every corner when given)")
    p.add_argument("--stops", default=None, metavar="FILE.toml",
                   help="travel stops: a TOML file with [stops] free_travel_compression_m, "
                        "free_travel_rebound_m, stiffness_N_m, progression_N_m3 (default: none; with "
                        "--vehicle: the file's, replaced on every corner when given)")
    p.add_argument("--model-vehicle", default=None, metavar="FILE.toml",
                   help="the car the laws are designed and predict with (a vehicle file of kind "
                        "'quarter', or with --vehicle one of the same kind); the plant stays as given: "
                        "model mismatch")
    p.add_argument("--model-damper", default=None, metavar="FILE",
                   help="the damper model of the laws (gain, predictor, inverse model, observer); "
                        "the plant keeps --damper")
    p.add_argument("--t-end", type=float, default=3.0, help="duration [s]")
    p.add_argument("--dt", type=float, default=1e-4, help="plant step [s]")
    p.add_argument("--control-dt", type=float, default=1e-3, help="controller sample time [s]")
    p.add_argument("--engine", choices=("numpy", "numba", "auto"), default="auto",
                   help="numpy reference, compiled kernel, or auto (default): the kernel, except for "
                        "tiny batches of built-in row laws, which numpy runs faster than the kernel loads")
    p.add_argument("--record-every", default="auto",
                   help="keep every N-th plant step of the time series; 'auto' records only for "
                        f"--out, all steps up to {RECORD_BUDGET:.0e} samples in total, then decimates "
                        "(never below 1 kHz). Every metric (RMS, peaks, settling, Wk) uses every step.")
    p.add_argument("--sensing", choices=("true", "estimated"), default="true",
                   help="laws read the true state and road (simulation idealisation, default) or the "
                        "Kalman observer's estimates from the sensors (with --vehicle: at every corner)")
    p.add_argument("--sensors", default=None, help="sensor file for --sensing estimated (TOML)")
    add_controller_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", default=None, help="directory for time series (npz) and a PNG plot")
    add_budget_args(p)
    # --- vehicle (half/full car): handled by cli/_vehicle.py ---
    p.add_argument("--vehicle", default=None, metavar="FILE.toml",
                   help="simulate the vehicle of this file (kind quarter | half | full) instead of the "
                        "quarter car of Table 3; see examples/vehicle_full.toml")
    p.add_argument("--preview", action="store_true",
                   help="with --vehicle: the rear corners' laws get the window of road heights their "
                        "wheels meet over the next L/v (the front road, already passed)")
    p.add_argument("--preview-sensor", default=None, metavar="FILE.toml",
                   help="a preview sensor ([preview] table: lookahead_s, height_noise_rms_m, bias_m, "
                        "latency_s, sample_time_s, dropout_rate_per_s, seed) gives every law the window of "
                        "road heights ahead (with --vehicle: ahead of the front axle, the rear laws L/v "
                        "further); see examples/preview_250ms.toml")
    # --- end vehicle ---
    p.set_defaults(func=named(_main, t_end="--t-end", dt="--dt", control_dt="--control-dt"))


def _names() -> list[str]:
    from ..control import controller_names
    return [n for n in controller_names() if n != "python"]




def quarter_vehicle(path: str | Path, option: str = "--model-vehicle"):
    """The quarter car (:class:`~mrsuspension.params.Vehicle`) of a vehicle file of kind 'quarter'."""
    from ..params import Vehicle
    from ..vehicle.io import load_vehicle
    vf = load_vehicle(path)
    if vf.vehicle.kind != "quarter":
        raise ParameterError(f"`{option}` needs a vehicle file of kind 'quarter' for the quarter car "
                             f"(got kind {vf.vehicle.kind!r})")
    c = vf.vehicle.corners[0]
    extra = getattr(vf, "plant", None) or {}
    return Vehicle(sprung_mass=vf.vehicle.sprung_mass, unsprung_mass=c.unsprung_mass,
                   spring_stiffness=c.spring_stiffness, tire_stiffness=c.tire_stiffness,
                   passive_damping=c.passive_damping, **extra)


def plant_vehicle(args):
    """The quarter car of ``--tyre``, ``--tire-damping`` and ``--stops`` (Table 3 otherwise)."""
    from ..params import Vehicle
    stops = load_stops(args.stops) if getattr(args, "stops", None) else None
    td = getattr(args, "tire_damping", None)
    if td is not None and td > 0:
        from .._validate import plausible
        plausible("--tire-damping", td, "damping")     # as with --vehicle: beyond 1e7 N s/m is a unit slip
    try:
        return Vehicle(tire_contact=getattr(args, "tyre", None) or "linear",
                       tire_damping=getattr(args, "tire_damping", None) or 0.0, stops=stops)
    except ValueError as exc:
        raise ParameterError(f"`--tire-damping`: {exc}") from None


def build_scenarios(args) -> tuple[list, list[dict]]:
    """Scenarios and their labels from parsed arguments (every combination)."""
    from ..params import Actuator, SigmoidDamper
    from ..roads import make_road
    from ..simulate import Scenario

    text = args.controller if args.controller is not None else (
        "" if getattr(args, "controller_file", None) else "passive")
    choices = controller_choices(comma_list(text, "--controller"), args)
    if not choices:
        raise ParameterError(f"`--controller` {args.controller!r} names no controller; give e.g. "
                             "--controller passive,skyhook")
    delays = [d / 1000.0 for d in parse_values(args.delay_ms, "--delay-ms")]
    design = (None if args.design_delay_ms is None
              else [d / 1000.0 for d in parse_values(args.design_delay_ms, "--design-delay-ms")])
    seeds = _seeds(args.seeds, getattr(args, "seed", None))
    damper = SigmoidDamper()
    if args.damper:
        damper = damper_option(args.damper, "--damper")
    current_file_limit(choices, damper, args)
    check_design_delay_used(choices, args)
    check_file_settings_used(choices, args)
    vehicle = plant_vehicle(args)
    model_vehicle = quarter_vehicle(args.model_vehicle) if getattr(args, "model_vehicle", None) else None
    model_damper = None
    if getattr(args, "model_damper", None):
        model_damper = damper_option(args.model_damper, "--model-damper")
    profile = delay_file_option(args)
    max_delay = max(0.1, max(delays) + 0.01, 0.0 if profile is None else float(profile.max()) + 0.01)
    preview = None
    if getattr(args, "preview_sensor", None):
        from ..preview_sensor import load_preview_sensor
        preview = load_preview_sensor(args.preview_sensor)
        with naming("--preview-sensor"):
            preview.samples(args.control_dt)     # its times must be whole controller samples
        warn_unread_preview([c.name for c in choices], "--preview-sensor")
    scenarios, labels = [], []
    for choice, delay, dd, seed in itertools.product(choices, delays, design or [None], seeds):
        name = choice.name
        params = {}
        if name in ("dd_smc", "smc", "smith", "dd_smc_comfort") and "design_delay" not in choice.params:
            params["design_delay"] = delay if dd is None else dd
        ctrl = choice.build(**params)
        check_horizon(ctrl, delay, args.control_dt, "--control-dt")
        road = make_road(args.road, speed=args.speed, seed=seed)
        act = Actuator(delay=delay, reading=args.reading, max_delay=max_delay)
        scenarios.append(Scenario(controller=ctrl, road=road, actuator=act, damper=damper,
                                  passive_damping=args.layout == "parallel", vehicle=vehicle,
                                  model_vehicle=model_vehicle, model_damper=model_damper,
                                  preview=preview, delay_profile=profile))
        labels.append({"controller": choice.label, "delay_s": delay,
                       "design_delay_s": params.get("design_delay"), "seed": seed, "road": args.road,
                       "reading": args.reading, "layout": args.layout,
                       "tyre": vehicle.tire_contact}
                      | ({"stops": vehicle.stops.to_dict()} if vehicle.stops is not None else {})
                      | ({"model_vehicle": str(args.model_vehicle)} if model_vehicle is not None else {})
                      | ({"model_damper": str(args.model_damper)} if model_damper is not None else {})
                      | ({"preview_sensor": preview.describe()} if preview is not None else {})
                      | ({"delay_file": str(args.delay_file), "delay_max_s": float(profile.max())}
                         if profile is not None else {})
                      | ({"params": dict(choice.params)} if choice.params and name != "open_loop" else {})
                      | ({"controller_file": choice.source} if choice.source else {}))
    return scenarios, labels



def _main(args) -> int:
    if getattr(args, "vehicle", None):  # --- vehicle: the half/full car engine ---
        from ._vehicle import main_vehicle
        return main_vehicle(args)
    if getattr(args, "preview", False):
        raise ParameterError("`--preview` needs --vehicle (the rear laws read the road the front wheels passed); "
                             "the quarter car has no front axle: give --preview-sensor FILE.toml instead")
    from ..simulate import simulate
    from ..summary import scenario_metrics

    seeds = precheck(args)
    if args.sensors and args.sensing != "estimated":
        raise ParameterError("`--sensors` needs `--sensing estimated`")
    scenarios, labels = build_scenarios(args)

    record, every = record_plan(args.record_every, len(scenarios), args.t_end, args.dt)
    # Series only when --out (or an explicit --record-every) asks: every metric
    # comes from the engine's running accumulators otherwise.
    record = record and (bool(args.out) or str(args.record_every) != "auto")
    if args.out and not record:
        raise ParameterError("`--out` needs recorded series; pass `--record-every N` or fewer scenarios")
    _say_seeds(seeds)
    sensors = None
    if args.sensing == "estimated":
        from ..sensing import SensorSet, load_sensors
        sensors = load_sensors(args.sensors) if args.sensors else SensorSet(sample_time=args.control_dt)
        with naming("--sensors"):
            sensors.check_sample_time(args.control_dt)     # equal to --control-dt
    elif args.sensors:
        raise ParameterError("`--sensors` needs `--sensing estimated`")
    with progress_line(f"simulating {len(scenarios)} scenario(s)", args.engine) as progress:
        if sensors is not None:
            from ..sensing.closed_loop import simulate_sensed
            res = simulate_sensed(scenarios, sensors, t_end=args.t_end, dt=args.dt, control_dt=args.control_dt,
                                  progress=progress, record=record, record_every=every,
                                  engine=args.engine).result
        else:
            res = simulate(scenarios, t_end=args.t_end, dt=args.dt, control_dt=args.control_dt,
                           engine=args.engine, progress=progress, record=record, record_every=every)
    start = getattr(scenarios[0].road, "start", 0.0)
    rows = [dict(lab, metrics=scenario_metrics(res, i, excitation_start=start), message=res.message[i])
            for i, lab in enumerate(labels)]
    if args.out:
        _write_out(Path(args.out), res, labels)
    if args.json:
        print(dump_json({"units": "SI (m, s, m/s^2, N, A)", "t_end_s": args.t_end, "dt_s": args.dt,
                         "control_dt_s": args.control_dt, "engine": res.engine,
                         "seeds": sorted({lab["seed"] for lab in labels}), "scenarios": rows}))
    else:
        for row in rows:
            m = row["metrics"]
            print(f"{row['controller']:>12} delay {1000 * row['delay_s']:5.1f} ms seed {row['seed']}: "
                  f"a_b rms {_f(m['body_acc_rms_m_s2'])} m/s2 peak {_f(m['body_acc_peak_m_s2'])}, "
                  f"defl rms {_f(m['deflection_rms_m'], 100)} cm, tyre rms "
                  f"{_f(m['tire_deflection_rms_m'], 100)} cm  [{m['status']}]"
                  + ("" if row["message"] == "completed" else f" {row['message']}"))
    return 0 if res.success else 1




def _write_out(out: Path, res, labels) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._files import save_figure_atomic, save_npz

    out.mkdir(parents=True, exist_ok=True)
    save_npz(out / "timeseries.npz", time=res.time, states=res.states,
                        body_acceleration=res.body_acceleration,
                        suspension_deflection=res.suspension_deflection,
                        tire_deflection=res.tire_deflection, tire_load=res.tire_load, road=res.road,
                        current_command=res.current_command, current_applied=res.current_applied,
                        damper_force=res.damper_force, status=np.array(res.status),
                        labels=np.array([dump_json(lab) for lab in labels]))
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, lab in enumerate(labels[:12]):
        name = f"{lab['controller']} {1000 * lab['delay_s']:.0f} ms"
        axes[0].plot(res.time, res.body_acceleration[i], lw=0.8, label=name)
        axes[1].plot(res.time, 100 * res.suspension_deflection[i], lw=0.8)
        axes[2].plot(res.time, 100 * res.tire_deflection[i], lw=0.8)
    axes[0].set_ylabel("body acceleration [m/s²]")
    axes[1].set_ylabel("suspension deflection [cm]")
    axes[2].set_ylabel("tyre deflection [cm]")
    axes[2].set_xlabel("time [s]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, out / "simulate.png", dpi=120)
    plt.close(fig)
