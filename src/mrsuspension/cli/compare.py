"""``mrsuspension compare RIG.csv [RIG2.csv ...] --controller dd_smc``: rig runs
against their simulated replay, Tables 8-10 layout, PSD overlays (Figs. 23, 25)."""
from __future__ import annotations

from ..errors import DataFileError, ParameterError
from ..params import Actuator
from ._args import dump_json, parse_values, plot_file

__all__ = ["register"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "compare", help="rig runs against simulation (Tables 8-10, PSDs of Figs. 23/25)",
        description="Replay each rig run's road in simulation with the chosen controller and "
                    "compare RMS body acceleration, suspension deflection and tyre dynamic load "
                    "(Tables 8-10). Columns: time, road, body_acceleration, "
                    "suspension_deflection, and tire_load or wheel_displacement.")
    p.add_argument("files", nargs="+", metavar="RIG.csv", help="rig run(s)")
    p.add_argument("--controller", action="append", metavar="NAME",
                   help="controller of each run (dd_smc, smc, smith, passive, ...); give one for "
                        "all runs or one per file (default dd_smc)")
    p.add_argument("--design-delay-ms", type=float, default=None,
                   help="design delay of dd_smc/smc/smith [ms] (default: their 28 ms)")
    p.add_argument("--delay-ms", type=float, default=28.0,
                   help="actuator transport delay in the simulation [ms] (28, Section IV)")
    p.add_argument("--lag-ms", default=None, metavar="RISE,FALL",
                   help="asymmetric lag instead, as 95 %% times [ms], e.g. 21,27 (from "
                        "`damper response`)")
    p.add_argument("--damper", metavar="FILE", help="damper file (JSON/TOML from `damper fit`)")
    p.add_argument("--layout", choices=("parallel", "replace"), default="parallel",
                   help="MR damper beside c_s (Eq. 3, default) or replacing it")
    p.add_argument("--start", type=float, default=1.0, help="metrics from this time [s] (1)")
    p.add_argument("--engine", choices=("numpy", "numba"), default="numba")
    p.add_argument("--column", action="append", metavar="NAME=HEADER", help="map a quantity to a header")
    p.add_argument("--unit", action="append", metavar="NAME=UNIT", help="unit of a column without one")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="PNG", help="write the PSD overlays")
    p.set_defaults(func=_main)


def _main(args) -> int:
    from ..lab.compare import compare_run, comparison_table, plot_psd
    from ..lab.io import parse_assignments, read_record
    from ._args import damper_option

    from .._validate import plausible
    plot_file(args.plot, "--plot")
    plausible("--delay-ms", args.delay_ms, "delay_ms")
    if args.design_delay_ms is not None:
        plausible("--design-delay-ms", args.design_delay_ms, "delay_ms")
    names = args.controller or ["dd_smc"]
    if len(names) not in (1, len(args.files)):
        raise ParameterError(f"`--controller` must be given once or once per file ({len(args.files)}); "
                         f"got {len(names)}")
    if len(names) == 1:
        names = names * len(args.files)
    from ..control import closed_loop_names
    unknown = [n for n in names if n not in closed_loop_names()]
    if unknown:
        raise ParameterError(f"`--controller` {unknown[0]!r} is not a registered closed-loop controller; choose "
                             f"one of {', '.join(closed_loop_names())}")
    if args.design_delay_ms is not None and not any(n in ("dd_smc", "smc", "smith") for n in names):
        raise ParameterError(f"`--design-delay-ms` is the design delay of dd_smc, smc and smith; no run's "
                             f"controller ({', '.join(dict.fromkeys(names))}) takes it: drop it")
    import os
    for i, (path, name) in enumerate(zip(args.files, names)):
        for q, m in list(zip(args.files, names))[:i]:
            if name == m and os.path.exists(path) and os.path.exists(q) and os.path.samefile(path, q):
                raise ParameterError(f"rig run {path!r} is given twice with controller {name!r} (as {q!r}); "
                                     "give it once")
    if args.lag_ms:
        parts = parse_values(args.lag_ms, "--lag-ms")
        if len(parts) != 2 or "," not in args.lag_ms or min(parts) <= 0:
            raise ParameterError(f"`--lag-ms` must be RISE,FALL (got {args.lag_ms!r})")
        for v in parts:
            plausible("--lag-ms", v, "delay_ms")
        actuator = Actuator.from_response_times(parts[0] / 1e3, parts[1] / 1e3)
    else:
        actuator = Actuator(delay=args.delay_ms / 1e3, max_delay=max(0.1, 1.5e-3 * args.delay_ms))
    damper = damper_option(args.damper, "--damper") if args.damper else None
    column_map = parse_assignments(args.column, "--column")
    units = parse_assignments(args.unit, "--unit")
    runs = []
    for path, name in zip(args.files, names):
        rec = read_record(path, required=("time", "road", "body_acceleration", "suspension_deflection"),
                          optional=("tire_load", "wheel_displacement"), column_map=column_map,
                          units=units)
        params = {}
        if args.design_delay_ms is not None and name in ("dd_smc", "smc", "smith"):
            params["design_delay"] = args.design_delay_ms / 1e3
        try:
            runs.append(compare_run(
                rec["time"], rec["road"], rec["body_acceleration"], rec["suspension_deflection"],
                rec.columns.get("tire_load"), rec.columns.get("wheel_displacement"),
                controller=name, controller_params=params, damper=damper, actuator=actuator,
                passive_damping=args.layout == "parallel", start=args.start, engine=args.engine,
                source=rec.source))
        except ValueError as exc:
            cols = ", ".join(f"{q} <- {h!r}" for q, h in rec.headers.items())
            raise DataFileError(f"{rec.source} ({cols}): {exc}") from None
    if args.plot:
        plot_psd(runs, args.plot)
    ok = all(r.success for r in runs)
    if args.json:
        print(dump_json({"runs": [r.to_dict() for r in runs], "success": ok}, indent=2))
        return 0 if ok else 1
    print(comparison_table(runs))
    for r in runs:
        print(r.message)
    return 0 if ok else 1
