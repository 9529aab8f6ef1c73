"""``mrsuspension bound``: the clairvoyant optimal semi-active bound on a road record."""
from __future__ import annotations

import sys
from pathlib import Path

from ._args import add_budget_args, check_run_size, comma_list, dump_json, named, output_dir

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser(
        "bound", help="the clairvoyant optimal current history for a road record (CasADi + IPOPT)",
        description="Best found commanded-current history with the whole road known in advance "
                    "(same car, damper, delay and layout as `simulate`), its replay through the "
                    "simulator, and the gap of every controller to it.")
    p.add_argument("--road", default="bump", help="bump | random | eq22 | iso-A..iso-H")
    p.add_argument("--speed", type=float, default=None, help="vehicle speed [m/s] (default: the paper's)")
    p.add_argument("--seed", type=int, default=0, help="road seed (random roads)")
    p.add_argument("--t-end", type=float, default=2.0, help="record length [s]")
    p.add_argument("--delay-ms", type=float, default=0.0, help="actuator delay [ms]")
    p.add_argument("--layout", choices=("parallel", "replace"), default="parallel",
                   help="MR damper beside c_s (Eq. 3, default) or replacing it")
    p.add_argument("--damper", default=None, help="damper parameter file (JSON/TOML from `damper fit`)")
    p.add_argument("--weight", default="body_acc=1",
                   help="cost weights NAME=VALUE,... of body_acc, deflection, tire_deflection, "
                        "tire_load, body_acc_wk (each times the mean square of its signal, SI)")
    p.add_argument("--starts", default=None,
                   help="comma list of starts: constant and controller names "
                        "(default skyhook,pred_lqr: the starts that won on training records), or all")
    p.add_argument("--solver", choices=("ipopt", "fatrop"), default="ipopt",
                   help="NLP solver: IPOPT (default, the reference) or FATROP (the same NLP in stage "
                        "form, Riccati linear algebra)")
    p.add_argument("--dt", type=float, default=1e-4, help="plant step of the simulator [s]")
    p.add_argument("--control-dt", type=float, default=1e-3, help="controller sample [s]")
    p.add_argument("--substep", type=float, default=5e-4, help="RK4 substep of the transcription [s]")
    p.add_argument("--max-iter", type=int, default=1000, help="solver iterations per start")
    p.add_argument("--workers", type=int, default=None,
                   help="processes solving the starts side by side (default: one per CPU, at most "
                        "one per start; the result does not depend on it)")
    p.add_argument("--no-jit", action="store_true",
                   help="interpret the NLP's functions (SX) instead of compiling them with gcc/cc")
    p.add_argument("--no-gap", action="store_true", help="skip the gap table of the controllers")
    p.add_argument("--gap-controllers", default=None,
                   help="controllers of the gap table (default: every registered one)")
    p.add_argument("--engine", choices=("numpy", "numba"), default=None)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_budget_args(p)
    p.add_argument("--out", default=None,
                   help="directory for current.csv (time,current: the commanded current), "
                        "bound.npz and bound.json")
    # the solver's own messages name its parameters; these are their options
    p.set_defaults(func=named(_main, t_end="--t-end", dt="--dt", control_dt="--control-dt", substep="--substep",
                              max_iter="--max-iter", workers="--workers"))


#: Largest ``--max-iter``: IPOPT and FATROP count iterations in a C int.
MAX_ITER = 2 ** 31 - 1


def _main(args) -> int:
    from ..errors import ParameterError
    from ..optimal.bound import CostWeights, gap_table, optimal_bound, replay
    from ..params import Actuator, SigmoidDamper
    from ..roads import make_road
    from ..simulate import Scenario

    # Everything is validated before the (long) solve.
    from .._validate import plausible, plausible_speed
    output_dir(args.out, "--out", lock=True)
    if args.speed is not None:
        plausible_speed("--speed", args.speed)
    plausible("--delay-ms", args.delay_ms, "delay_ms")
    if args.seed < 0:
        raise ParameterError(f"`--seed` must be a non-negative integer (got {args.seed})")
    from ._args import _below_limit
    _below_limit(args.seed, "--seed")
    for opt in ("t_end", "dt", "control_dt", "substep"):
        if not getattr(args, opt) > 0:
            raise ParameterError(f"`--{opt.replace('_', '-')}` must be positive [s] (got {getattr(args, opt):g})")
    if args.max_iter > MAX_ITER:      # IPOPT's counter is a C int: a larger one wrapped to no iteration at all
        raise ParameterError(f"`--max-iter` {args.max_iter} is beyond the solver's 32-bit iteration counter "
                             f"(at most {MAX_ITER}); give e.g. 1000")
    if args.no_gap and args.gap_controllers is not None:
        raise ParameterError("`--gap-controllers` lists the controllers of the gap table that `--no-gap` skips; "
                             "give one of them, not both")
    if str(args.road).strip().lower() == "zero":
        raise ParameterError("`--road zero` leaves the car at rest: the bound has nothing to reject (its replay "
                             "check then fails on signals of zero); give a road, e.g. --road bump or iso-B")
    check_run_size(f"bound ({args.t_end:g} s at dt {args.dt:g} s)", steps=args.t_end / args.dt * 20,
                   memory=args.t_end / args.substep * 2e4, args=args,
                   hint="shorten --t-end or coarsen --dt/--substep")
    weights = CostWeights.parse(args.weight)
    if args.delay_ms < 0:
        raise ParameterError(f"`--delay-ms` must be non-negative (got {args.delay_ms:g})")
    damper = SigmoidDamper()
    if args.damper:
        from ._args import damper_option
        damper = damper_option(args.damper, "--damper")
    delay = args.delay_ms / 1000.0
    road = make_road(args.road, speed=args.speed, seed=args.seed)
    sc = Scenario(road=road, damper=damper, passive_damping=args.layout == "parallel",
                  actuator=Actuator(delay=delay, max_delay=max(0.1, delay + 0.01)))
    starts = None if args.starts is None else comma_list(args.starts, "--starts", unique=True)
    if starts == ["all"]:
        starts = "all"
    gap_names = None if args.gap_controllers is None else comma_list(args.gap_controllers, "--gap-controllers",
                                                                        unique=True)
    if gap_names is not None:
        from ..control import controller_names
        bad = [n for n in gap_names if n not in controller_names()]
        if bad:
            raise ParameterError(f"`--gap-controllers`: unknown controller {bad[0]!r}")
        if not gap_names:
            raise ParameterError(f"`--gap-controllers` {args.gap_controllers!r} names no controller; give e.g. "
                                 "passive,skyhook, or pass --no-gap")

    def say(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    if args.engine == "numpy":     # the starts, the replay and the gap table are simulated records
        from ._args import warn_numpy_engine
        warn_numpy_engine((1 if args.no_gap else 3) * args.t_end / args.dt)
    res = optimal_bound(sc, t_end=args.t_end, dt=args.dt, control_dt=args.control_dt,
                        substep=args.substep, weights=weights, starts=starts, max_iter=args.max_iter,
                        jit=False if args.no_jit else None, engine=args.engine, workers=args.workers,
                        solver=args.solver,
                        progress=say)
    paths = res.write(args.out) if args.out else {}
    check = replay(res, engine=args.engine)
    say(f"bound: {check.message}")
    rows = [] if args.no_gap else gap_table(res, gap_names, reference=check.metrics, engine=args.engine)
    # The printed metrics are the simulator's for the commanded history (what `simulate
    # --controller open_loop --current-file` reproduces); the transcription's sit beside them
    # and the replay check says how far apart they are.
    keys = ("body_acc_rms_m_s2", "deflection_rms_m", "tire_deflection_rms_m", "tire_load_rms_N",
            "body_acc_weighted_rms_m_s2", "cost")
    simulated = {k: check.metrics[k] for k in keys if check.metrics.get(k) is not None}
    doc = {"units": "SI (m, s, m/s^2, N, A)", "road": args.road, "seed": args.seed,
           "speed_m_s": getattr(road, "speed", None), **res.to_dict(), **simulated,
           "transcription": res.metrics, "replay": check.to_dict(), "gap": rows, "files": paths}
    if args.out:
        from .._files import write_text
        write_text(Path(args.out, "bound.json"), dump_json(doc, indent=1))
    if args.json:
        print(dump_json(doc))
    else:
        m = simulated
        print(f"bound ({res.label}, {res.status}, start {res.best_start}, {res.iterations} iterations): "
              f"cost {res.cost:.6g}, a_b rms {m['body_acc_rms_m_s2']:.4f} m/s2, defl rms "
              f"{100 * m['deflection_rms_m']:.3f} cm, tyre load rms {m['tire_load_rms_N']:.1f} N")
        print(check.message)
        for r in rows:
            g = r.get("gap_body_acc_rms_m_s2")
            print(f"{r['controller']:>14}: a_b rms {r['body_acc_rms_m_s2']:.4f} m/s2, gap "
                  f"{'n/a' if g is None else f'{g:+.3f}'} [{r['status']}; {r['car']}]")
    if not res.success:
        # The best iterate is printed and written above; the failure is one line.
        print(f"mrsuspension bound: error: {res.message}", file=sys.stderr)
        return 1
    return 0 if check.success else 1
