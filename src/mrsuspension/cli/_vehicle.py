"""``mrsuspension simulate --vehicle FILE.toml``: the half and full car from the command line.

Called by :mod:`.simulate` when ``--vehicle`` is given; the other options keep
their meaning (controllers, road, speed, delays, seeds, layout, engine,
``--out``). ``--delay-ms`` sets the delay of every axle whose file does not fix
``delay_ms``; ``--tyre``, ``--tire-damping`` and ``--stops``, when given,
replace the file's tyre contact, tyre damping and stops on every corner. Each
scenario's JSON row holds the body's ``metrics``, per corner the quarter car's
metric keys (:mod:`mrsuspension.vehicle.comfort`: the tyre-contact and
travel-stop keys among them) and the run's status ``message``.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ._args import comma_list, damper_option, delay_file_option, dump_json, naming, parse_values, progress_line

__all__ = ["build_vehicle_scenarios", "main_vehicle"]


def build_vehicle_scenarios(args) -> tuple[list, list[dict], object]:
    """Vehicle scenarios, their labels and the loaded file from parsed ``simulate`` arguments."""
    import argparse
    import dataclasses

    from ..control.registry import parse_param
    from ..params import SigmoidDamper
    from ..roads import make_road
    from ..vehicle import PerCorner, VehicleRoad, VehicleScenario
    from ..vehicle.control import VEHICLE_CONTROLLERS
    from ..vehicle.io import load_vehicle
    from ._controllers import (_fields, check_design_delay_used, check_file_settings_used, check_horizon, controller_choices,
                               current_file_limit, warn_unread_preview)
    from ._args import simulate_seeds as _seeds

    damper = SigmoidDamper()
    if args.damper:
        damper = damper_option(args.damper, "--damper")
    vf = load_vehicle(args.vehicle, damper=damper)
    model_file = load_vehicle(args.model_vehicle, damper=damper) if args.model_vehicle else None
    if model_file is not None and model_file.vehicle.kind != vf.vehicle.kind:
        raise ParameterError(f"`--model-vehicle` must be a {vf.vehicle.kind} car like --vehicle (got a "
                             f"{model_file.vehicle.kind} car in {args.model_vehicle})")
    profile = delay_file_option(args)
    max_delay = 0.1 if profile is None else max(0.1, float(profile.max()) + 0.01)
    model_damper = None
    if args.model_damper:
        model_damper = damper_option(args.model_damper, "--model-damper")
    plant = _plant_options(args)
    text = args.controller if args.controller is not None else (
        "" if getattr(args, "controller_file", None) else "passive")
    names = comma_list(text, "--controller")
    # Vehicle-only controllers (modal_skyhook) take `--param [modal_skyhook.]NAME=VALUE`;
    # every other name goes through the registry as for the quarter car.
    vehicle_params: dict = {n: {} for n in names if n in VEHICLE_CONTROLLERS}
    reg = [n for n in names if n not in VEHICLE_CONTROLLERS]
    rest = []
    for ptext in getattr(args, "param", []) or []:
        key, value = parse_param(ptext)
        target, dot, pname = key.rpartition(".")
        hit = False
        for n in vehicle_params:
            if (not dot or target == n) and pname in {f.name for f in dataclasses.fields(VEHICLE_CONTROLLERS[n])}:
                vehicle_params[n][pname] = value
                hit = True
        if dot and target in vehicle_params:
            continue
        if not dot and hit and not any(pname in _fields(n) for n in reg):
            continue
        rest.append(ptext)
    if rest and not reg and not getattr(args, "controller_file", None):
        raise ParameterError(f"`--param {rest[0]}`: no listed controller ({', '.join(names)}) has that "
                             "parameter")
    sub = argparse.Namespace(**{**vars(args), "param": rest})
    choices = controller_choices(reg, sub) if (reg or getattr(args, "controller_file", None)) else []
    current_file_limit(choices, damper, args)
    # a vehicle law (modal_skyhook) has no design delay either
    check_design_delay_used(choices, args, shown=names + [c.label for c in choices if c.source is not None])
    check_file_settings_used(choices, args)
    for n, kw in vehicle_params.items():
        VEHICLE_CONTROLLERS[n](**kw)            # validates the gains now, before any run
    by_name = iter(c for c in choices if c.source is None)
    entries = [(n, None) if n in VEHICLE_CONTROLLERS else (n, next(by_name)) for n in names]
    entries += [(c.label, c) for c in choices if c.source is not None]
    if not entries:
        raise ParameterError(f"`--controller` {args.controller!r} names no controller; give e.g. "
                             "--controller passive,skyhook")
    delays = [d / 1000.0 for d in parse_values(args.delay_ms, "--delay-ms")]
    if any(d < 0 for d in delays):
        raise ParameterError(f"`--delay-ms` must be non-negative (got {args.delay_ms!r})")
    design = (None if args.design_delay_ms is None
              else [d / 1000.0 for d in parse_values(args.design_delay_ms, "--design-delay-ms")])
    seeds = _seeds(args.seeds, getattr(args, "seed", None))
    preview = bool(getattr(args, "preview", False))
    if preview and vf.vehicle.kind == "quarter":
        raise ParameterError(f"`--preview` (wheelbase preview) needs a half or full car, and {args.vehicle} is a "
                             "quarter car (no rear wheel); give --preview-sensor FILE.toml (a sensor ahead of "
                             "the wheel) instead")
    sensor = None
    if getattr(args, "preview_sensor", None):
        from ..preview_sensor import load_preview_sensor
        sensor = load_preview_sensor(args.preview_sensor)
        with naming("--preview-sensor"):
            sensor.samples(args.control_dt)     # its times must be whole controller samples
        if preview:
            raise ParameterError("give --preview (the rear laws read the front road passed) or "
                                 "--preview-sensor (every corner reads the sensor), not both")
    if (preview or sensor is not None) and all(c is not None for _, c in entries):   # vehicle laws: may read it
        warn_unread_preview([c.name for _, c in entries], "--preview" if preview else "--preview-sensor")
    scenarios, labels = [], []
    for (name, choice), delay, dd, seed in itertools.product(entries, delays, design or [None], seeds):
        if choice is None:
            ctrl = VEHICLE_CONTROLLERS[name](**vehicle_params[name])
        else:
            own = "design_delay" in choice.params
            has = "design_delay" in {f.name for f in dataclasses.fields(type(choice.build()))}
            extra = {"design_delay": dd} if (dd is not None and has and not own) else {}
            ctrl = PerCorner(choice.build(**extra), design_delay_from_actuator=dd is None and not own)
            check_horizon(ctrl, delay, args.control_dt, "--control-dt")
        base = make_road(args.road, speed=args.speed, seed=seed)
        # A deterministic road (bump, zero) has one profile: "independent" tracks are the same profile.
        tracks = vf.tracks if hasattr(base, "seed") or vf.tracks != "independent" else "identical"
        speed = None
        if getattr(base, "speed", None) is None and vf.vehicle.kind != "quarter":
            if args.speed is None:     # e.g. --road zero: the rear wheels' delay L/v needs a speed
                raise ParameterError(f"`--road {args.road}` has no speed of its own; give --speed in m/s for "
                                     "the rear wheels' delay L/v, e.g. --speed 20")
            speed = args.speed
        road = VehicleRoad(base, tracks=tracks, side=vf.side, speed=speed)
        vehicle = vf.with_delay(delay, reading=args.reading, max_delay=max_delay)
        if plant:
            vehicle = vehicle.with_plant(**plant)
        scenarios.append(VehicleScenario(vehicle=vehicle, controller=ctrl, road=road,
                                         passive_damping=args.layout == "parallel", preview=preview,
                                         preview_sensor=sensor, model_damper=model_damper, delay_profile=profile,
                                         model_vehicle=(None if model_file is None else
                                                        model_file.with_delay(delay, reading=args.reading,
                                                                              max_delay=max_delay))))
        labels.append({"controller": name, "delay_s": delay, "design_delay_s": dd, "seed": seed,
                       **({"params": dict(choice.params)} if choice is not None and choice.params else {}),
                       **({"params": dict(vehicle_params[name])} if choice is None and vehicle_params[name] else {}),
                       **({"model_vehicle": str(args.model_vehicle)} if model_file is not None else {}),
                       **({"model_damper": str(args.model_damper)} if model_damper is not None else {}),
                       **({"delay_file": str(args.delay_file), "delay_max_s": float(profile.max())}
                          if profile is not None else {}),
                       "road": args.road, "layout": args.layout, "reading": args.reading, "tracks": tracks,
                       "side": vf.side,
                       "corner_delay_s": {c: float(k.actuator.delay)
                                          for c, k in zip(vehicle.corner_names, vehicle.corners)},
                       "corner_plant": {c: {"tyre": k.tire_contact, "tire_damping_N_s_m": k.tire_damping,
                                            "stops": None if k.stops is None else k.stops.to_dict()}
                                        for c, k in zip(vehicle.corner_names, vehicle.corners)}})
    return scenarios, labels, vf


def _plant_options(args) -> dict:
    """``--tyre``, ``--tire-damping`` and ``--stops`` where given (they replace the file's)."""
    from ._args import load_stops
    out = {}
    if getattr(args, "tyre", None) is not None:
        out["tire_contact"] = args.tyre
    if getattr(args, "tire_damping", None) is not None:
        td = args.tire_damping
        if not (td == td and 0.0 <= td <= 1e7):
            raise ParameterError(f"`--tire-damping` must be a non-negative tyre damping in N s/m, e.g. 100 "
                                 f"(got {td!r})")
        out["tire_damping"] = float(td)
    if getattr(args, "stops", None):
        out["stops"] = load_stops(args.stops)
    return out


def main_vehicle(args) -> int:
    """Run the vehicle batch of ``simulate --vehicle`` and print or write its metrics."""
    from ..vehicle import run_vehicles
    from ._args import precheck_simulate as precheck, record_plan, say_seeds as _say_seeds

    seeds = precheck(args, corners=4)
    if args.sensors and args.sensing != "estimated":
        raise ParameterError("`--sensors` needs `--sensing estimated`")
    sensors = None
    if args.sensing == "estimated":
        from ..sensing import SensorSet, load_sensors
        sensors = load_sensors(args.sensors) if args.sensors else SensorSet(sample_time=args.control_dt)
        with naming("--sensors"):
            sensors.check_sample_time(args.control_dt)     # equal to --control-dt
    scenarios, labels, vf = build_vehicle_scenarios(args)
    nc = scenarios[0].vehicle.n_corners
    # The rear tracks replay the front road L/v later from a delay line of L/v in road
    # samples (two per plant step) on each side: a crawl speed makes it huge.
    lags = [(sc.vehicle.wheelbase / sc.road.road_speed, sc.road.road_speed) for sc in scenarios
            if sc.vehicle.kind != "quarter" and sc.road.road_speed]
    if lags:
        from ._args import check_run_size
        lag, v = max(lags)
        check_run_size(f"the rear wheels' road delay L/v = {lag:.3g} s at {v:g} m/s", steps=0.0,
                       memory=2 * 2 * 3 * 8 * lag / args.dt, args=args,
                       hint="give the speed in m/s (--speed), e.g. 20 for 72 km/h")

    # A vehicle records nc corners: budget as nc quarter cars.
    record, every = record_plan(args.record_every, len(scenarios) * nc, args.t_end, args.dt)
    # Series only when --out (or an explicit --record-every) asks, as for the quarter car:
    # every metric (a_v and its components, each corner's Wk and settling) comes from the
    # engine's running accumulators otherwise, and memory stays flat in --t-end.
    record = record and (bool(args.out) or str(args.record_every) != "auto")
    if args.out and not record:
        raise ParameterError("`--out` needs recorded series; pass `--record-every N` or fewer scenarios")
    _say_seeds(seeds)
    with progress_line(f"simulating {len(scenarios)} vehicle scenario(s)", args.engine) as progress:
        res = run_vehicles(scenarios, t_end=args.t_end, dt=args.dt, control_dt=args.control_dt,
                           engine=args.engine, progress=progress,
                           record=record, record_every=every, sensors=sensors)
    start = scenarios[0].road.start
    rows = []
    for i, lab in enumerate(labels):
        m = res.metrics(i, excitation_start=start)
        rows.append(dict(lab, metrics=m["metrics"], corners=m["corners"], message=res.message[i],
                         wheelbase_delay_s=float(res.wheelbase_delay_s[i]),
                         wheelbase_delay_applied_s=float(res.wheelbase_delay_applied_s[i])))
    if args.out:
        _write_out(Path(args.out), res, labels)
    if args.json:
        v = scenarios[0].vehicle
        print(dump_json({"units": "SI (m, rad, s, m/s^2, rad/s^2, N, A)", "t_end_s": args.t_end,
                         "dt_s": args.dt, "control_dt_s": args.control_dt, "engine": res.engine,
                         "seeds": sorted({lab["seed"] for lab in labels}),
                         "vehicle": {"file": vf.path, "kind": v.kind, "corners": list(v.corner_names),
                                     "body_dofs": list(v.body_dofs), "wheelbase_m": v.wheelbase,
                                     "track_width_m": v.track_width},
                         "scenarios": rows}))
    else:
        for row in rows:
            m = row["metrics"]
            from ._args import metric_text as _f
            extra = "".join(f", {d} acc rms {_f(m[f'{d}_acc_rms_rad_s2'])} rad/s2"
                            for d in ("pitch", "roll") if f"{d}_acc_rms_rad_s2" in m)
            av = f", a_v {_f(m['a_v_m_s2'])} m/s2" if "a_v_m_s2" in m else ""
            print(f"{row['controller']:>14} delay {1000 * row['delay_s']:5.1f} ms seed {row['seed']}: "
                  f"heave acc rms {_f(m['heave_acc_rms_m_s2'])} m/s2{extra}{av}{_contact_text(row)}  "
                  f"[{m['status']}]" + ("" if row["message"] == "completed" else f" {row['message']}"))
    return 0 if res.success else 1


def _contact_text(row) -> str:
    """Lift-off and stop contact of a row's corners, summed over the corners (text output)."""
    c = row["corners"].values()
    if any(q.get("lift_off_time_s") is None for q in c):
        return ""
    lift = sum(q["lift_off_time_s"] for q in c)
    flights = sum(q["lift_off_count"] for q in c)
    stops = sum(q["stop_contact_time_s"] for q in c)
    return f", lift-off {lift:.4f} s in {flights} flight(s), stop contact {stops:.4f} s (all corners)"


def _write_out(out: Path, res, labels) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._files import save_figure_atomic, save_npz

    out.mkdir(parents=True, exist_ok=True)
    series = {f"corner_{k}": v for k, v in res.corner_series.items()}
    save_npz(out / "vehicle_timeseries.npz", time=res.time, states=res.states,
                        body_acceleration=res.body_acceleration, body_dofs=np.array(res.body_dofs),
                        corner_names=np.array(res.corner_names), status=np.array(res.status),
                        labels=np.array([dump_json(lab) for lab in labels]), **series)
    nb = len(res.body_dofs)
    fig, axes = plt.subplots(nb + 1, 1, figsize=(8, 2.6 * (nb + 1)), sharex=True)
    units = {"heave": "m/s²", "pitch": "rad/s²", "roll": "rad/s²"}
    for i, lab in enumerate(labels[:12]):
        name = f"{lab['controller']} {1000 * lab['delay_s']:.0f} ms"
        for j, dof in enumerate(res.body_dofs):
            axes[j].plot(res.time, res.body_acceleration[i, :, j], lw=0.8, label=name if j == 0 else None)
        axes[nb].plot(res.time, res.corner_series["tire_load"][i, :, 0], lw=0.8)
    for j, dof in enumerate(res.body_dofs):
        axes[j].set_ylabel(f"{dof} acc. [{units[dof]}]")
    axes[nb].set_ylabel(f"tyre load {res.corner_names[0]} [N]")
    axes[nb].set_xlabel("time [s]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, out / "vehicle.png", dpi=120)
    plt.close(fig)
