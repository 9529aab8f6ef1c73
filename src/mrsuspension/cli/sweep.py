"""``mrsuspension sweep`` and ``mrsuspension sweep-report``: thin wrappers of :mod:`mrsuspension.sweep`."""
from __future__ import annotations

import argparse
import sys

from ..errors import ParameterError
from ._args import add_budget_args, check_run_size, dump_json, named, output_dir

__all__ = ["register"]


def _print_json(obj) -> None:
    print(dump_json(obj, indent=1))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="run a design study (grid or Monte Carlo) locally or on a dask cluster",
        description="Run every scenario of a TOML study file in chunks, in process, on a dask "
                    "LocalCluster or on a running dask cluster, and store one row per scenario in "
                    "Parquet as chunks finish. Progress (scenarios done, rate, ETA) goes to stderr; "
                    "a JSON summary to stdout.")
    p.add_argument("study", help="study file (TOML); see mrsuspension.sweep.study for the format")
    p.add_argument("--out", required=True, help="sweep directory (created)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes: 1 runs in process, N > 1 starts a dask "
                        "LocalCluster (default: all cores)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out: keep finished chunks, run the rest")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the study and print its plan without running it")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_budget_args(p)
    p.set_defaults(func=_sweep)

    r = subparsers.add_parser(
        "sweep-report", help="plots, sensitivity ranking and worst cases of a sweep",
        description="Summarise a sweep directory: metric against parameter for each axis, a "
                    "sensitivity ranking, the worst-case scenarios and every diverged run, each "
                    "with a study file that reproduces it.")
    r.add_argument("directory", help="sweep directory written by `mrsuspension sweep`")
    r.add_argument("--out", default=None, help="report directory (default DIR/report)")
    r.add_argument("--metric", default=None,
                   help="metric that ranks the worst cases (default body_acc_rms_m_s2 if kept)")
    r.add_argument("--top", type=int, default=5, help="worst cases listed per metric (default 5)")
    r.add_argument("--no-plots", action="store_true", help="skip the figures")
    r.set_defaults(func=named(_report, metric="--metric", top="--top"))


def _need_pyarrow() -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise ParameterError("sweeps store their results with pyarrow; install the extra: "
                         "pip install 'mrsuspension[distributed]'") from None


def _sweep(args: argparse.Namespace) -> int:
    _need_pyarrow()
    from ..sweep import load_study, run_sweep
    from ..sweep.runner import numba_available, resolve_engine

    study = load_study(args.study)
    if not args.dry_run:
        output_dir(args.out, "--out", lock=True)
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"`--workers` must be a positive integer (got {args.workers})")
    n = study.n_scenarios
    check_run_size(f"study {study.name!r} ({n:g} scenarios of {study.t_end:g} s at dt {study.dt:g} s)",
                   steps=n * study.t_end / study.dt, memory=n * (len(study.axes) + 4) * 8 * 4, args=args,
                   hint="use fewer grid values or samples, or shorten t_end_s")
    if args.dry_run:
        plan = study.plan()
        _print_json({"study": study.name, "n_scenarios": plan.n, "n_chunks": len(plan.chunks),
                     "chunk_size": study.chunk_size, "engine_option": study.engine,
                     "engine": resolve_engine(study.engine), "numba_available": numba_available(),
                     "t_end_s": study.t_end, "dt_s": study.dt, "control_dt_s": study.control_dt,
                     "axes": [{"key": a.key, "mode": a.mode, "unit": a.unit,
                               **({"values": list(a.values)} if a.mode == "grid" else {}),
                               **({"distribution": a.distribution, **dict(a.arguments)}
                                  if a.mode == "distribution" else {}),
                               **({"same_as": a.link} if a.mode == "link" else {})}
                              for a in study.axes],
                     "samples": study.samples, "seed": study.seed, "metrics": list(study.metrics)})
        return 0
    res = run_sweep(study, args.out, scheduler=args.scheduler, workers=args.workers,
                    resume=args.resume, progress=None if args.quiet else sys.stderr)
    _print_json(res.to_dict())
    return 0 if res.success else 1


def _report(args: argparse.Namespace) -> int:
    _need_pyarrow()
    from ..sweep.report import make_report

    if args.top < 1:
        raise ParameterError(f"`--top` must be a positive integer (got {args.top})")
    output_dir(args.out, "--out")
    rep = make_report(args.directory, out=args.out, metric=args.metric, top=args.top,
                      plots=not args.no_plots)
    _print_json(rep.to_dict())
    return 0
