"""``mrsuspension export``: write a controller with its observer as C99
(``mrs_controller.c`` / ``mrs_controller.h``)."""
from __future__ import annotations

from ._args import dump_json, named, output_dir
from ._runtime_args import add_runtime_arguments, build_runtime

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("export", help="export a controller and its observer as C99",
                       description="Generate mrs_controller.c/.h (mrs_init, mrs_step) from the same law, "
                                   "damper and observer definitions the simulator runs.")
    add_runtime_arguments(p)
    # A delay-aware law is exported for a delay and a layout that must be stated (no silent defaults).
    p.set_defaults(delay_ms=None, layout=None)
    p.add_argument("--preview-points", type=int, default=0, metavar="N",
                   help="points of the preview window the car's software hands in before each mrs_step "
                        "(mrs_set_preview; the road the wheel meets now and over the next N-1 samples); "
                        "0 (default): no preview")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=named(_main, preview_points="--preview-points", road_class="--road-class"))


#: Parameters that make a law delay-aware (its design delay or prediction horizon).
_DELAY_FIELDS = ("design_delay", "horizon")


def _delay_and_layout(args, require: bool = True) -> None:
    """Fill ``--delay-ms`` / ``--layout`` from the controller file or the defaults
    (0 ms, parallel); with ``require`` (export) a delay-aware law must have both stated."""
    from dataclasses import fields

    from ..control import controller_class
    from ..errors import ParameterError
    from ._controllers import controller_choices
    choices = controller_choices([args.controller] if args.controller else [], args)
    name = choices[0].name if len(choices) == 1 else None
    cls = controller_class(name) if name else None
    aware = cls is not None and any(f.name in _DELAY_FIELDS for f in fields(cls))
    given = {}
    for c in choices:       # the controller files' top-level delay_ms / layout (validated)
        given |= c.settings
    if args.delay_ms is None and "delay_ms" in given:
        args.delay_ms = given["delay_ms"]
    if args.layout is None and "layout" in given:
        args.layout = given["layout"]
    missing = [opt for opt, v in (("--delay-ms", args.delay_ms), ("--layout", args.layout)) if v is None]
    if require and aware and missing:
        raise ParameterError(f"`{name}` is delay-aware: give {' and '.join(missing)} (e.g. --delay-ms 28 "
                             "--layout replace, as benchmarked) or `delay_ms`/`layout` in the controller file")
    args.delay_ms = 0.0 if args.delay_ms is None else args.delay_ms
    args.layout = "parallel" if args.layout is None else args.layout


def _main(args) -> int:
    from ..export import export_c

    _delay_and_layout(args)
    output_dir(args.out, "--out", lock=True)
    rt = build_runtime(args, backend="python")
    if args.preview_points:
        from ._controllers import warn_unread_preview
        warn_unread_preview([rt.controller.name], "--preview-points")
    res = export_c(rt, args.out)
    if args.json:
        print(dump_json(dict(res.summary(), controller=rt.controller.describe(), observer=args.observer,
                             sample_time_s=rt.sample_time, delay_s=rt.actuator.delay, layout=args.layout)))
    else:
        print(f"wrote {res.c_path} and {res.h_path} ({res.state_doubles} doubles of state, "
              f"{len(res.functions)} functions)")
    return 0
