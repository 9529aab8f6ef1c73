"""``mrsuspension export``: write a controller with its observer as C99
(``mrs_controller.c`` / ``mrs_controller.h``)."""
from __future__ import annotations

from ._args import dump_json, output_dir
from ._runtime_args import add_runtime_arguments, build_runtime

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("export", help="export a controller and its observer as C99",
                       description="Generate mrs_controller.c/.h (mrs_init, mrs_step) from the same law, "
                                   "damper and observer definitions the simulator runs.")
    add_runtime_arguments(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=_main)


def _main(args) -> int:
    from ..export import export_c

    output_dir(args.out, "--out", lock=True)
    rt = build_runtime(args, backend="python")
    res = export_c(rt, args.out)
    if args.json:
        print(dump_json(dict(res.summary(), controller=rt.controller.describe(), observer=args.observer,
                             sample_time_s=rt.sample_time, delay_s=rt.actuator.delay)))
    else:
        print(f"wrote {res.c_path} and {res.h_path} ({res.state_doubles} doubles of state, "
              f"{len(res.functions)} functions)")
    return 0
