"""``mrsuspension tune``: NSGA-II tuning of a controller on training roads, Pareto front on test roads."""
from __future__ import annotations

import sys

from ._args import add_budget_args, check_run_size, dump_json, output_dir

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser(
        "tune", help="multi-objective tuning of a controller's parameters (NSGA-II, optuna)",
        description="Tune the parameters declared in a tune file on its training roads (one batch "
                    "per generation), report the Pareto front on its test roads and write the "
                    "chosen gains as a --controller-file TOML. Resumable: run again with the same "
                    "--out to continue.")
    p.add_argument("file", help="tune file (TOML), e.g. examples/tune_pred_lqr.toml")
    p.add_argument("--out", required=True, help="directory: tune.db, pareto.json, chosen.toml")
    p.add_argument("--scheduler", default=None, help="dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--generations", type=int, default=None, help="override run.generations")
    p.add_argument("--population", type=int, default=None, help="override run.population")
    p.add_argument("--t-end", type=float, default=None, help="override run.t_end [s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_budget_args(p)
    p.set_defaults(func=_main)


def _main(args) -> int:
    from dataclasses import replace

    from ..errors import ParameterError
    from ..optimal.tune import load_tune_file, tune

    spec = load_tune_file(args.file)
    over = {}
    for name, v in (("generations", args.generations), ("population", args.population)):
        if v is not None:
            if v < (1 if name == "generations" else 2):
                raise ParameterError(f"`--{name}` must be a positive integer (population >= 2)")
            over[name] = v
    if args.t_end is not None:
        if not args.t_end > 0:
            raise ParameterError("`--t-end` must be positive [s]")
        over["t_end"] = args.t_end
    if args.t_end is not None and args.t_end < spec.control_dt:
        raise ParameterError(f"`--t-end` ({args.t_end:g} s) must cover at least one controller sample "
                             f"(`run.control_dt` = {spec.control_dt:g} s of {args.file})")
    try:
        spec = replace(spec, **over)
    except ParameterError as exc:       # the grid's check, in the words of the option
        raise ParameterError(str(exc).replace("`run.t_end`", "`--t-end`") if "t_end" in over else str(exc)) \
            from None
    # Every check before tune.db is created or a scheduler is waited for (the file's own
    # values are checked by load_tune_file).
    roads = len(spec.training) + len(spec.test)
    check_run_size(f"tune ({spec.generations} generations x {spec.population} x {roads} roads of "
                   f"{spec.t_end:g} s)", steps=spec.generations * spec.population * roads
                   * spec.t_end / spec.dt, args=args, hint="lower run.generations, run.population or "
                   "run.t_end")
    output_dir(args.out, "--out", lock=True)
    if args.scheduler is not None:
        from ..sweep.runner import _connect
        _connect(args.scheduler).close()       # an unreachable scheduler fails within seconds
    res = tune(spec, args.out, scheduler=args.scheduler, progress=sys.stderr)
    if args.json:
        print(dump_json(res.to_dict()))
    else:
        print(res.message)
        print("chosen: " + ", ".join(f"{k} = {v:.4g}" for k, v in res.chosen.items()))
        print("  training: " + ", ".join(f"{k} {v:.3f}" for k, v in res.chosen_train.items())
              + " (x passive)")
        print("  test:     " + ", ".join(f"{k} {v:.3f}" for k, v in res.chosen_test.items())
              + " (x passive)")
        print(f"{res.plant_steps:.3g} plant steps in {res.elapsed_s:.1f} s "
              f"({res.plant_steps_per_s:.3g} steps/s, {res.executor})")
    return 0
