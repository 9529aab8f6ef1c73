"""``mrsuspension reproduce``: the paper's simulation section into a report."""
from __future__ import annotations

import sys
import time
from pathlib import Path

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's simulated tables and figures",
                       description="Run every simulated experiment of Zhu et al. (2022) and write "
                                   "results.json, tables/*.csv, figures/*.png and report.md to --out.")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--quick", action="store_true", help="short records and a thin delay grid (for tests)")
    p.add_argument("--engine", choices=("numba", "numpy"), default=None,
                   help="simulation engine (default: numba when available)")
    p.add_argument("--fresh", action="store_true",
                   help="compute every step again instead of loading the steps an identical earlier "
                        "run finished (kept in OUT/.resume)")
    p.add_argument("--damper", default=None,
                   help="damper parameter file (JSON/TOML, e.g. from `damper fit`); default Table 3")
    from ._controllers import add_controller_args
    add_controller_args(p, current_file=False, law_module=False)
    p.set_defaults(func=_main)


def _main(args) -> int:
    from ._args import output_dir
    output_dir(args.out, "--out", lock=True)      # before the (slow) imports and any step
    from ..experiments.reproduce import run_all
    from ..experiments.resume import StepStore
    from ..experiments.setup import Setup, default_engine
    from ..report.render import write_report

    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    setup = Setup(engine=args.engine or default_engine())
    if args.engine == "numpy" and not args.quick:
        import warnings
        warnings.warn("--engine numpy runs every section on the numpy reference engine (about 2e3 plant "
                      "time steps per second): hours instead of minutes; it is meant for --quick checks")
    if args.damper:
        from ..lab import load_damper
        setup = setup.with_(damper=load_damper(args.damper))
    if args.param or args.controller_file:
        from ..control import controller_names
        from ..experiments.control_benchmark import BENCHMARK_CONTROLLERS
        from ..experiments.setup import ALL_CONTROLLERS
        from ._controllers import controller_choices, warn_file_settings_unread
        known = set(controller_names())
        # every controller the report runs (the paper's, the baselines, the benchmark's)
        names = [n for n in dict.fromkeys(ALL_CONTROLLERS + BENCHMARK_CONTROLLERS)
                 if n != "passive" and n in known]
        if args.controller_file:
            from ..control.registry import load_controller_file
            names = [n for n in names if n not in {load_controller_file(f)[0] for f in args.controller_file}]
        choices = controller_choices(names, args)
        warn_file_settings_unread(choices, "reproduce", "which runs each controller at the report's own "
                                  "delays (0-45 ms) and layouts")
        setup = setup.with_(controller_params={c.name: dict(c.params) for c in choices if c.params})
    # Every finished step is kept in OUT/.resume: an interrupted run resumes, and a rerun
    # with the same inputs and code loads what it finished (--fresh: compute again).
    store = StepStore(Path(args.out) / ".resume", {"quick": args.quick, "setup": setup.as_dict()}, say,
                      reuse=not args.fresh)
    # The kernel's compile (one variant serves every section) runs first, in a process of
    # its own, while the background process computes the LMI criteria and compiles the
    # bound's NLP; then the bound, the estimated-state section and the preview benchmark
    # run in the background process beside the paper's sections and the control benchmark here.
    from ..experiments.background import Background
    from ..experiments.reproduce import BENCHMARK_STEP, CRITICAL_STEP, critical_delays
    from ..sensing import ADXL357_NOISE_DENSITY, Sensor, SensorSet
    from ..sensing.report import sensing_comparison, sensing_markdown
    # The control benchmark's faulted row runs in the batch of the estimated-state section.
    from ..experiments.control_benchmark import BENCHMARK_FAULTS, FAULT_TARGET, comfort_smc_margins
    from ..report.control_benchmark import fault_row, fault_row_markdown
    # The production set of examples/sensors.toml: ADXL357 noise (data sheet Rev. A, 75 ug/sqrt(Hz)),
    # residual biases of half the 20 degC offset drift (0.75 mg/degC), a 12-bit stroke sensor.
    production = SensorSet(
        body_acc=Sensor(ADXL357_NOISE_DENSITY, 0.07, 1000.0, source="ADXL357 data sheet Rev. A"),
        wheel_acc=Sensor(ADXL357_NOISE_DENSITY, -0.05, 1000.0, source="ADXL357 data sheet Rev. A"),
        deflection=Sensor(5e-7, 0.0, 1000.0, source="12-bit stroke sensor over 150 mm (ours)"))
    sensing_label = "estimated against true states; pred_lqr with sensor faults"
    sensing_kw = dict(sensors=production, seeds=(100,) if args.quick else tuple(range(100, 110)),
                      t_end=1.0 if args.quick else 8.0, metrics_start=0.2 if args.quick else 2.0,
                      params=setup.controller_params or None, faults=BENCHMARK_FAULTS)
    from ..report.optimal import (BOUND_STEP, FREQUENCY_STEP, bound_kwargs, bound_section, frequency_kwargs,
                                  frequency_section, prepare_bound_section)
    from ..experiments.preview_benchmark import run_preview_benchmark
    preview_label = "preview benchmark (preview sensor, pred_lqr and mpc, held-out seeds)"
    preview_kw = dict(seeds=(100, 101) if args.quick else tuple(range(100, 110)),
                      t_end=0.5 if args.quick else 5.0, engine=setup.engine,
                      lengths=(0.0, 0.028, 0.25) if args.quick else None)
    preview_kw = {k: v for k, v in preview_kw.items() if v is not None}
    # The compile's process ends when it is done, so that no process holds the compiler's
    # memory afterwards; the kernel's jobs are queued once it is on disk (each loads it).
    # It compiles at LLVM optimisation level 1 (numba's documented NUMBA_OPT; 3 by default):
    # the kernel's arithmetic is written on explicit <8 x double> lanes without fast-math, so
    # the code gives the same bits, and the compile, on the first run's critical path, takes
    # about 2 s (10-15 %) less; level 3's code ran the row and predictor laws 7-8 % faster in
    # the latest measurement (README, Speed). Later processes load that code from the disk cache.
    with Background() as bg, Background(env={"NUMBA_OPT": "1"}) as compiler:
        jobs: dict = {}
        # The background jobs queued after the bound, in their order there: the
        # estimated-state section, the preview benchmark (quarter car, compiled engine), the
        # frequency benchmark. Whatever of them has not started there when this process is
        # done with its own sections runs here (claim_pending): when the bound takes longer
        # than the sections here. Key -> (step label, function, positional and keyword arguments).
        movable = {"sensing": (sensing_label, sensing_comparison, (("pred_lqr",),), sensing_kw),
                   "preview": (preview_label, run_preview_benchmark, (), preview_kw),
                   "freq": (FREQUENCY_STEP, frequency_section, (), frequency_kwargs(args.quick, setup.engine))}

        def queue_background() -> None:
            # The bound (its NLP from the disk cache, IPOPT from one start:
            # report.optimal.REPRODUCE_STARTS) first, beside the paper's sections and the
            # control benchmark here; then the movable jobs.
            if not store.has(BOUND_STEP):
                jobs["bound"] = bg.submit(bound_section, **bound_kwargs(args.quick, setup.engine))
            for key, (label, func, pos, kw) in movable.items():
                if not store.has(label):
                    jobs[key] = bg.submit(func, *pos, **kw)

        # The LMI criteria first, in the background process beside the compile (this
        # process then never loads the LMI solvers: about 45 MB less at its peak).
        if not store.has(CRITICAL_STEP):
            jobs["critical"] = bg.submit(critical_delays)
        if not store.has(BENCHMARK_STEP):
            jobs["margins"] = bg.submit(comfort_smc_margins)
        warm = None
        if setup.engine == "numba" and not store.has(BENCHMARK_STEP):
            from ..simulate.kernel import warmup
            warm = compiler.submit(warmup)
            # The bound's NLP needs no kernel: it is compiled (into its disk cache) here,
            # beside the kernel's compile, and the bound later loads it.
            if not store.has(BOUND_STEP):
                jobs["bound_nlp"] = bg.submit(prepare_bound_section, **bound_kwargs(args.quick, setup.engine))
        else:
            queue_background()
        compile_row = []

        def wait_for_kernel() -> None:
            try:
                w, _ = compiler.result(warm)
                say(f"compiled kernel, process of its own: {w.message}")
                compile_row.append((w.seconds, w.message))
            except Exception as exc:  # noqa: BLE001 - the kernel is then compiled on first use
                say(f"compiled kernel: the compile in a process of its own failed ({type(exc).__name__}: "
                    f"{exc}); compiling it on first use")
            finally:
                compiler.close()
                queue_background()

        beside = []   # steps computed in the background process

        def beside_step(job, label, compute):
            """The background job's result (its own time), or ``compute()`` here if it failed."""
            if job is not None:
                try:
                    out = bg.result(job)
                    beside.append(label)
                    return out
                except Exception as exc:  # noqa: BLE001 - computed here instead
                    say(f"{label}: the background process failed ({type(exc).__name__}: {exc}); "
                        "computing it here")
            t = time.perf_counter()
            return compute(), time.perf_counter() - t

        claimed: dict = {}   # the movable jobs this process took over: (result, seconds)

        def claim_pending() -> None:
            """Run here the movable jobs that have not started there yet (the last queued
            first): once this process is done with its own sections the other one may
            still be solving the bound, and its queue would wait for it."""
            for key in reversed(movable):
                label, func, pos, kw = movable[key]
                job = jobs.get(key)
                if job is not None and job.cancel():
                    say(f"{label} ... (here: the background process is still busy)")
                    t = time.perf_counter()
                    claimed[key] = (func(*pos, **kw), time.perf_counter() - t)

        def taken(key):
            """A movable job's result: claimed here, else :func:`beside_step`'s."""
            label, func, pos, kw = movable[key]
            return claimed.pop(key) if key in claimed else beside_step(jobs.get(key), label,
                                                                      lambda: func(*pos, **kw))

        rep = run_all(quick=args.quick, setup=setup, progress=say, store=store,
                      before_kernel=wait_for_kernel if warm is not None else None,
                      critical_step=lambda: beside_step(jobs.get("critical"), CRITICAL_STEP, critical_delays),
                      benchmark_margins=lambda: beside_step(jobs.get("margins"), "dd_smc_comfort margins",
                                                            comfort_smc_margins)[0])
        paths = write_report(rep, Path(args.out))
        claim_pending()
        # The clairvoyant bound (layout replace, 28 ms) and the frequency-domain benchmark.
        import json

        from .._jsonutil import dumps
        from ..report.optimal import reproduce_optimal
        say("clairvoyant optimal bound and frequency-domain benchmark ...")
        op = reproduce_optimal(Path(args.out), quick=args.quick, engine=setup.engine, progress=say, store=store,
                               bound_step=lambda: beside_step(jobs.get("bound"), BOUND_STEP, lambda: bound_section(
                                   **bound_kwargs(args.quick, setup.engine), progress=say)),
                               frequency_step=lambda: taken("freq"))
        report = Path(paths["report"])
        from .._files import write_text
        write_text(report, report.read_text() + "\n" + Path(op["markdown"]).read_text())
        # The best predictor law with sensors and the observer beside the same law with true states,
        # and (the control benchmark's faulted row) with sensor faults, in the batch of the estimated run.
        say("estimated against true states (sensors, Kalman observer), and with sensor faults ...")

        sens = store.run(sensing_label, lambda: taken("sensing"), timed=True)
        say("preview benchmark ...")
        preview = store.run(preview_label, lambda: taken("preview"), timed=True)
        nlp_s = None
        if "bound_nlp" in jobs:
            try:
                nlp_s = bg.result(jobs["bound_nlp"])[1]
            except Exception as exc:  # noqa: BLE001 - the bound then built its NLP itself
                say(f"the bound's NLP in the background process failed ({type(exc).__name__}: {exc}); "
                    "the bound built it itself")
    faulted = fault_row(sens, FAULT_TARGET)
    sens = {k: v for k, v in sens.items() if k != "faults"}
    write_text(report, report.read_text() + "\n" + sensing_markdown(sens) + "\n" + fault_row_markdown(faulted))
    results = Path(paths["results"])
    doc = json.loads(results.read_text())
    optimal = json.loads(Path(op["json"]).read_text())
    from ..report.preview import preview_figure, preview_json, preview_markdown
    fig = preview_figure(preview, optimal.get("bound"), Path(args.out) / "figures" / "preview_gap.png")
    write_text(report, report.read_text() + "\n" + preview_markdown(preview, optimal.get("bound"), fig))
    doc["preview"] = preview_json(preview, optimal.get("bound"))
    bound = optimal.get("bound") or {}
    for key, unit in (("time", "time_s"), ("current", "current_A")):   # the commanded history
        if key in bound:
            bound[unit] = bound.pop(key)
    if isinstance((bound.get("bound") or {}).get("weights"), dict):
        bound["bound"]["weights"]["unit"] = "1 / (signal unit)^2: cost = sum of weight x mean square"
    doc["optimal"] = optimal
    doc["sensing"] = sens
    if isinstance(doc.get("control_benchmark"), dict):
        doc["control_benchmark"]["pred_lqr_with_faults"] = faulted
    from ..report.timings import timings_markdown
    doc.setdefault("extra", {})["timings_s"] = {k: round(v, 3) for k, v in store.compute_s.items()}
    write_text(results, dumps(doc, indent=1))
    table = timings_markdown(store.compute_s, store.loaded, total_s=time.perf_counter() - t0, beside=beside,
                             kernel=compile_row[0] if compile_row else None, bound_nlp_s=nlp_s)
    write_text(report, report.read_text() + "\n" + table)
    print(table, file=sys.stderr)
    say("done")
    say(f"wrote {paths['report']}, {paths['results']}, {len(paths['tables'])} tables, "
        f"{len(paths['figures'])} figures")
    return 0
