"""``mrsuspension freq``: sine-road gains per frequency, comfort and road-holding indices."""
from __future__ import annotations

import sys

import numpy as np

from ._args import (add_budget_args, check_run_size, comma_list, dump_json, named, no_repeats, parse_values,
                    plot_file)

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser(
        "freq", help="frequency-domain benchmark of controllers on sine roads",
        description="Gains |a_b|/|z_r| and |F_tyre|/|z_r| per frequency from the settled cycles of "
                    "sine roads of one velocity amplitude, and the comfort and road-holding indices "
                    "(soft MR damper 0, hard 1).")
    p.add_argument("--controller", default="passive,skyhook,clipped_lqr",
                   help="controller names, comma separated")
    p.add_argument("--delay-ms", default="0", help="actuator delays [ms], e.g. 0,28")
    p.add_argument("--f-min", type=float, default=0.5, help="lowest frequency [Hz]")
    p.add_argument("--f-max", type=float, default=25.0, help="highest frequency [Hz]")
    p.add_argument("--n-frequencies", type=int, default=40, help="log-spaced frequencies")
    p.add_argument("--velocity", type=float, default=0.05, help="road velocity amplitude V [m/s]")
    p.add_argument("--settle", type=float, default=None,
                   help="transient left out before the measured windows [s] (default: 5 with --window, "
                        "else 3 in the parallel layout and 20 in the replace layout)")
    p.add_argument("--window", type=float, default=None,
                   help="one measured window [s] shared by all frequencies, which are then snapped to "
                        "multiples of 1/window (e.g. --window 20 --settle 5 --start rest, the long-record "
                        "method); default: each frequency its own whole cycles, at least --min-window")
    p.add_argument("--min-window", type=float, default=None,
                   help="shortest per-frequency window of whole cycles [s] (default 1 in the parallel "
                        "layout, 20 in the replace layout)")
    p.add_argument("--reference-settle", type=float, default=None,
                   help="settle of the soft / hard references [s] (per-frequency windows only; default 8 "
                        "in the parallel layout, 20 in the replace layout)")
    p.add_argument("--start", choices=("periodic", "rest"), default="periodic",
                   help="initial state: the linear passive car's periodic response (default) or rest")
    p.add_argument("--layout", choices=("parallel", "replace"), default="parallel")
    p.add_argument("--dt", type=float, default=1e-4, help="plant step [s]")
    p.add_argument("--control-dt", type=float, default=1e-3, help="controller sample [s]")
    p.add_argument("--engine", choices=("numpy", "numba"), default=None)
    p.add_argument("--bound-frequencies", default=None,
                   help="also the clairvoyant optimal bound's gains at these frequencies [Hz], comma "
                        "list of multiples of 1/--bound-window (one NLP each: slow)")
    p.add_argument("--bound-window", type=float, default=None, help="the bound's measured window [s] (2)")
    p.add_argument("--bound-settle", type=float, default=None, help="the bound's transient left out [s] (0.5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, help="PNG of the gains")
    add_budget_args(p)
    p.set_defaults(func=named(_main, dt="--dt", control_dt="--control-dt", window="--window", settle="--settle",
                              min_window="--min-window", reference_settle="--reference-settle",
                              velocity_amplitude="--velocity"))


def _main(args) -> int:
    from .._validate import plausible
    from ..control import closed_loop_names
    from ..errors import ParameterError
    from ..optimal.freq import (COMFORT_BAND_HZ, ROAD_HOLDING_BAND_HZ, cycle_windows, frequency_benchmark,
                                frequency_grid, resolve_timing)

    plot_file(args.plot, "--plot")
    for opt in ("settle", "window", "min_window", "reference_settle", "dt", "control_dt", "bound_window",
                "velocity", "f_min", "f_max"):
        v = getattr(args, opt)
        if v is not None and not v > 0:
            raise ParameterError(f"`--{opt.replace('_', '-')}` must be positive (got {v:g})")
    if args.window is not None and (args.min_window is not None or args.reference_settle is not None):
        raise ParameterError("`--min-window` and `--reference-settle` belong to the per-frequency windows; "
                             "drop them or drop `--window`")
    tm = resolve_timing(args.layout == "parallel", args.window, args.settle, args.reference_settle,
                        args.min_window)
    plausible("--velocity", args.velocity, "road_velocity")
    if not args.f_min < args.f_max:
        raise ParameterError(f"`--f-min` ({args.f_min:g} Hz) must be below `--f-max` ({args.f_max:g} Hz)")
    if args.f_max >= 0.25 / args.control_dt:     # the law samples each sine at least 4 times a cycle
        raise ParameterError(f"`--f-max` {args.f_max:g} Hz must stay below a quarter of the controller rate, "
                             f"1 / (4 --control-dt) = {0.25 / args.control_dt:g} Hz; lower --f-max or give a "
                             "finer --control-dt")
    given = [opt for opt, v in (("--bound-window", args.bound_window), ("--bound-settle", args.bound_settle))
             if v is not None]
    if given and not args.bound_frequencies:
        raise ParameterError(f"`{given[0]}` sets the optimal bound's run: give --bound-frequencies too, or drop it")
    args.bound_window = 2.0 if args.bound_window is None else args.bound_window
    args.bound_settle = 0.5 if args.bound_settle is None else args.bound_settle
    if args.bound_settle < 0:
        raise ParameterError(f"`--bound-settle` must be non-negative (got {args.bound_settle:g})")
    if args.n_frequencies < 2:
        raise ParameterError(f"`--n-frequencies` must be an integer >= 2 (got {args.n_frequencies})")
    names = comma_list(args.controller, "--controller", unique=True)
    if not names:
        raise ParameterError(f"`--controller` {args.controller!r} names no controller; give e.g. passive,skyhook")
    bad = [n for n in names if n not in closed_loop_names()]
    if bad:
        raise ParameterError(f"`--controller`: {bad[0]!r} is not a registered closed-loop controller")
    delays = [plausible("--delay-ms", d, "delay_ms") / 1000.0
              for d in no_repeats(parse_values(args.delay_ms, "--delay-ms"), "--delay-ms")]
    n_runs = args.n_frequencies * (max(1, len(names)) + 2) * len(delays)
    record = max(tm["settle"], tm["reference_settle"]) + (args.window or tm["min_window"] or 0.0)
    # The shortest record first: a huge --n-frequencies is refused before its grid is built.
    check_run_size(f"freq ({n_runs} sine runs of at least {record:g} s)",
                   steps=n_runs * record / args.dt, args=args,
                   hint="shorten --settle/--window, coarsen --dt or ask for fewer frequencies")
    f = frequency_grid(args.f_min, args.f_max, args.n_frequencies, window=args.window)
    for what, band in (("comfort", COMFORT_BAND_HZ), ("road-holding", ROAD_HOLDING_BAND_HZ)):
        inside = int(np.count_nonzero((f >= band[0]) & (f <= band[1])))
        if inside < 2:       # the index integrates over the band: one point gives a null index
            raise ParameterError(
                f"only {inside} of the frequencies ({', '.join(f'{x:g}' for x in f[:6])}"
                f"{', ...' if f.size > 6 else ''} Hz) lie in the {what} band {band[0]:g}-{band[1]:g} Hz; "
                "its index needs two: lower --f-min, ask for more --n-frequencies or lengthen --window")
    span = args.window if args.window is not None else float(cycle_windows(f, tm["min_window"])[1].max())
    record = max(tm["settle"], tm["reference_settle"]) + span
    check_run_size(f"freq ({n_runs} sine runs of at most {record:g} s)",
                   steps=n_runs * record / args.dt, memory=n_runs * record / args.dt * 8 * 4, args=args,
                   hint="shorten --settle/--window, coarsen --dt or ask for fewer frequencies")
    if args.engine == "numpy":
        from ._args import warn_numpy_engine
        warn_numpy_engine(2 * record / args.dt)     # two batches: the laws', the references'
    fb = None
    if args.bound_frequencies:
        fb = parse_values(args.bound_frequencies, "--bound-frequencies")
        bad_f = [x for x in fb if x <= 0 or abs(x * args.bound_window - round(x * args.bound_window)) > 1e-6]
        if bad_f:
            raise ParameterError(f"`--bound-frequencies`: {bad_f[0]:g} Hz is not a positive multiple of "
                                 f"1/--bound-window = {1 / args.bound_window:g} Hz")
        if max(fb) >= 0.25 / args.control_dt:      # as the benchmark's own frequencies (--f-max)
            raise ParameterError(f"`--bound-frequencies`: {max(fb):g} Hz must stay below a quarter of the "
                                 f"controller rate, 1 / (4 --control-dt) = {0.25 / args.control_dt:g} Hz")
    res = frequency_benchmark(names, delays, frequencies=f, velocity_amplitude=args.velocity,
                              settle=tm["settle"], window=args.window, start=args.start,
                              min_window=None if args.window is not None else tm["min_window"],
                              reference_settle=None if args.window is not None else tm["reference_settle"],
                              passive_damping=args.layout == "parallel", dt=args.dt,
                              control_dt=args.control_dt, engine=args.engine,
                              progress=lambda m: print(m, file=sys.stderr, flush=True))
    if fb:
        from dataclasses import replace

        from ..optimal.freq import frequency_bound
        bound = {f"{1000 * d:g}ms": frequency_bound(
            fb, d, velocity_amplitude=args.velocity, settle=args.bound_settle, window=args.bound_window,
            passive_damping=args.layout == "parallel", dt=args.dt, control_dt=args.control_dt,
            engine=args.engine, progress=lambda m: print(m, file=sys.stderr, flush=True)) for d in delays}
        res = replace(res, bound=bound)
    if args.plot:
        from ..report.optimal import frequency_figure
        frequency_figure(res, args.plot)
    if args.json:
        print(dump_json(res.to_dict()))
    else:
        print(f"{res.frequencies_hz.size} frequencies {res.frequencies_hz[0]:g}-{res.frequencies_hz[-1]:g} Hz, "
              f"{res.settings['n_scenarios']} scenarios in {res.elapsed_s:.1f} s")
        for i, c in enumerate(res.controllers):
            for j, d in enumerate(res.delays_s):
                bad = int(np.sum(res.status[i, j] != "ok"))
                note = "" if bad == 0 else (f"  (diverged at {bad} of {res.status[i, j].size} frequencies: "
                                            "no index)")
                print(f"{c:>14} {1000 * d:5.1f} ms: comfort index {res.comfort_index[i, j]:+.3f}, "
                      f"road-holding index {res.road_holding_index[i, j]:+.3f}{note}")
    return 0 if res.success else 1
