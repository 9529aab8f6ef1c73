"""``mrsuspension runtime replay``: run a controller with its observer over a
recorded sensor file and write the current commands."""
from __future__ import annotations

from pathlib import Path

from ._args import dump_json, named, output_file
from ._runtime_args import add_runtime_arguments, build_runtime

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("runtime", help="run a controller on recorded sensor data",
                       description="The controller runtime outside the simulator.")
    rsub = p.add_subparsers(dest="runtime_command", metavar="ACTION")
    r = rsub.add_parser("replay", help="replay a sensor CSV (time,body_acc,wheel_acc,deflection)",
                        description="Feed every row of FILE.csv (one row per controller sample; units "
                                    "in brackets accepted, e.g. 'body_acc [g]'; nan/inf cells are faulty "
                                    "readings the runtime drops and counts) to the runtime, write "
                                    "time,current,mode and print the fault counters and fallback spans.")
    r.add_argument("file", help="sensor CSV file")
    add_runtime_arguments(r)
    # None: the controller file's top-level delay_ms / layout, else 0 ms and parallel (as export
    # reads them; a delay-aware law must have both stated)
    r.set_defaults(delay_ms=None, layout=None)
    r.add_argument("--out", default=None,
                   help="output CSV of time [s],current [A],mode (0 normal, 1 fallback; one row per input row)")
    r.add_argument("--backend", choices=("auto", "numba", "python"), default="auto",
                   help="run the step compiled by numba (auto: when it imports) or as plain Python")
    r.add_argument("--json", action="store_true", help="print a JSON summary")
    r.set_defaults(func=named(_replay, road_class="--road-class"))
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _replay(args) -> int:
    from ..runtime import read_sensor_csv, replay

    from .._validate import plausible
    from .export import _delay_and_layout
    # A delay-aware law needs its delay and layout stated, as for export (a replay at the
    # defaults, 0 ms and parallel, would be another controller than the one deployed).
    _delay_and_layout(args)
    output_file(args.out, "--out", inputs=(args.file,))
    plausible("--sample-time", args.sample_time, "sample_time")
    read_sensor_csv(args.file, sample_time=args.sample_time)     # bad input fails before compiling
    rt = build_runtime(args, backend=args.backend)
    res = replay(args.file, rt)
    if args.out:
        from .._files import write_text
        write_text(Path(args.out), "time [s],current [A],mode\n" + "".join(
            f"{t!r},{c!r},{m}\n" for t, c, m in zip(res.time.tolist(), res.current.tolist(),
                                                    res.mode.tolist())))
    summary = dict(res.summary(), controller=rt.controller.describe(), observer=args.observer,
                   backend=rt.backend, sample_time_s=rt.sample_time, delay_s=rt.actuator.delay, layout=args.layout,
                   out=args.out)
    if args.json:
        print(dump_json(summary))
    else:
        print(f"{summary['rows']} rows, current mean {summary['current_mean_A']:.4f} A, "
              f"rms {summary['current_rms_A']:.4f} A [{res.status}]"
              + (f" -> {args.out}" if args.out else ""))
        print(_fault_lines(res))
    return 0 if res.success else 1


def _fault_lines(res) -> str:
    """The mode at the end, the fallback spans and every non-zero fault counter."""
    f = res.faults or {}
    spans = res.mode_spans()
    lines = [f"mode at end: {f.get('mode', 'normal')}; fallback spans: "
             + (", ".join(f"{a:.3f}-{b:.3f} s" for a, b in spans) if spans else "none")]
    counters = [f"{k} {v}" for k, v in f.items() if k not in ("mode", "fault_flags", "faults") and v]
    lines.append("fault counters: " + (", ".join(counters) if counters else "none"))
    return "\n".join(lines)
