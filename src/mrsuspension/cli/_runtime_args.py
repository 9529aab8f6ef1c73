"""Arguments shared by ``mrsuspension runtime`` and ``mrsuspension export``:
the controller, its parameters, the observer, the car and the sensors."""
from __future__ import annotations

from ._controllers import add_controller_args, controller_choices

__all__ = ["add_runtime_arguments", "build_runtime"]


def add_runtime_arguments(p) -> None:
    p.add_argument("--controller", default=None,
                   help="controller name (e.g. skyhook, pred_lqr, dd_smc); or give --controller-file")
    add_controller_args(p, current_file=False)
    p.add_argument("--observer", choices=("kalman", "kalman_tv"), default="kalman",
                   help="Kalman observer with the steady-state gain (kalman) or the time-varying one (kalman_tv)")
    p.add_argument("--sensors", default=None, help="sensor file (TOML, e.g. examples/sensors.toml)")
    p.add_argument("--sample-time", type=float, default=1e-3, help="controller sample time [s]")
    p.add_argument("--delay-ms", type=float, default=0.0, help="actuator delay the controller assumes [ms]")
    p.add_argument("--layout", choices=("parallel", "replace"), default="parallel",
                   help="MR damper beside c_s (Eq. 3) or replacing it")
    p.add_argument("--damper", default=None, help="damper parameter file (JSON/TOML from `damper fit`)")
    p.add_argument("--road-class", default="B", type=lambda v: v.strip().upper(),
                   help="ISO 8608 class (A-H, either case, as --road iso-b) of the observer's road model")
    p.add_argument("--speed", type=float, default=20.0, help="vehicle speed of the observer's road model [m/s]")


def build_runtime(args, backend: str = "auto"):
    """A :class:`mrsuspension.runtime.Runtime` from parsed arguments (validated
    before any long computation)."""
    from ..errors import ParameterError
    from ..params import Actuator, SigmoidDamper
    from ..runtime import Runtime
    from ..sensing import KalmanObserver, SensorSet, load_sensors

    from .._validate import plausible
    plausible("--delay-ms", args.delay_ms, "delay_ms")
    plausible("--speed", args.speed, "road_model_speed")       # the observer's road model
    plausible("--sample-time", args.sample_time, "sample_time")
    choices = controller_choices([args.controller] if args.controller else [], args)
    if len(choices) != 1:
        raise ParameterError(f"give exactly one controller (--controller NAME or one --controller-file); "
                             f"got {len(choices)}")
    # The delay-aware sliding-mode laws design for the actuator delay unless told otherwise.
    ctrl = choices[0].build(design_delay=args.delay_ms / 1000.0)
    from ._controllers import check_horizon
    check_horizon(ctrl, args.delay_ms / 1000.0, args.sample_time, "--sample-time")
    sensors = load_sensors(args.sensors) if args.sensors else SensorSet(sample_time=args.sample_time)
    damper = SigmoidDamper()
    if args.damper:
        from ._args import damper_option
        damper = damper_option(args.damper, "--damper")
    kind = "time_varying" if args.observer == "kalman_tv" else "steady"
    observer = KalmanObserver(kind=kind, road_class=args.road_class, speed=args.speed)
    delay = args.delay_ms / 1000.0
    act = Actuator(delay=delay, max_delay=max(0.1, delay + 0.01))
    return Runtime(ctrl, observer, args.sample_time, damper=damper, actuator=act,
                   passive_damping=args.layout == "parallel", sensors=sensors, backend=backend,
                   preview_points=getattr(args, "preview_points", 0))
