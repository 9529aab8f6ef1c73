"""``mrsuspension damper``: the damper lab on CSV files.

``damper response FILE.csv``  response times of current steps (Section IV, Tables 1-2)
``damper fit FILE.csv``       Sigmoid identification, Eq. 1-2 (write-back with ``--save``)
"""
from __future__ import annotations

import argparse

from ..errors import DataFileError, ParameterError
from ..params import SigmoidDamper
from ._args import damper_option, dump_json, output_file, parse_values, plot_file, same_files

__all__ = ["register"]


def _common(p: argparse.ArgumentParser, several: bool = False) -> None:
    if several:
        p.add_argument("files", nargs="+", metavar="FILE",
                       help="CSV file(s), e.g. one per current as rigs export them (header row; "
                            "units in brackets or as a suffix, e.g. 'force [kN]' or 'force_kN')")
    else:
        p.add_argument("file", help="CSV file (header row; units in brackets or as a suffix, e.g. 'force [kN]' or "
                                          "'force_kN')")
    p.add_argument("--column", action="append", metavar="NAME=HEADER",
                   help="map a quantity to a header of the file, e.g. --column force=Kraft "
                        "(repeatable)")
    p.add_argument("--unit", action="append", metavar="NAME=UNIT",
                   help="unit of a column whose header has none, e.g. --unit force=kN (repeatable)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="PNG", help="write a figure")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "damper", help="damper lab: response time and Sigmoid identification from CSV files",
        description="Damper lab on measured CSV files (Section IV and Eq. 1-2 of the paper).")
    sub = parser.add_subparsers(dest="damper_command", metavar="ACTION")
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])

    r = sub.add_parser(
        "response", help="95 %% / 63.2 %% response times of current steps (Tables 1-2)",
        description="Time each current step of a force record (columns time, force, current; "
                    "optional displacement, velocity) from the command edge to 95 %% (paper, "
                    "after Koo et al. 2006) and 63.2 %% of the steady-state change of force; "
                    "fit a first-order lag with dead time; recommend an actuator model.")
    _common(r)
    r.add_argument("--method", choices=("auto", "sigmoid", "baseline"), default="auto",
                   help="removal of the velocity-dependent force: 'sigmoid' maps force to the "
                        "effective current through Eq. 1-2 fitted to the steady samples (needs "
                        "displacement); 'baseline' normalises between straight-line fits before "
                        "and after each edge; 'auto' (default): sigmoid if displacement is given")
    r.add_argument("--damper", metavar="FILE", help="Sigmoid model (JSON/TOML) for --method sigmoid "
                   "instead of fitting one to the record")
    r.add_argument("--min-step", type=float, default=0.05, help="smallest current step [A] (0.05)")
    r.add_argument("--pre-window", type=float, default=0.08, help="level window before an edge [s]")
    r.add_argument("--settle-window", default="0.1,0.25", metavar="START,END",
                   help="settled-level window after an edge [s] (0.1,0.25)")
    r.add_argument("--smooth", type=float, default=0.0,
                   help="moving-average width [s] before the crossing times (0: none)")
    r.set_defaults(func=_response)

    f = sub.add_parser(
        "fit", help="fit the Sigmoid model Eq. 1-2 to loops at several currents",
        description="Fit Eq. 1 per current then Eq. 2 across currents, and Eq. 1-2 jointly, "
                    "by bounded nonlinear least squares; confidence intervals from the "
                    "Jacobian; NRMSE and R^2 per current. Columns: displacement, force, "
                    "current, and velocity or time (velocity is then differentiated within "
                    "each block of increasing time). Several files are fitted together; with "
                    "a velocity column the time may restart per block.")
    _common(f, several=True)
    f.add_argument("--save", metavar="FILE", help="write the best model as a damper file "
                   "(.json or .toml) for simulate/reproduce --damper")
    f.add_argument("--confidence", type=float, default=0.95, help="confidence level (0.95)")
    f.add_argument("--current-tolerance", type=float, default=0.02,
                   help="currents closer than this [A] form one level (0.02)")
    f.set_defaults(func=_fit)


def _read(args, required, optional, path=None, monotonic_time: bool = True):
    from ..lab.io import parse_assignments, read_record

    return read_record(args.file if path is None else path, required=required, optional=optional,
                       column_map=parse_assignments(args.column, "--column"),
                       units=parse_assignments(args.unit, "--unit"), monotonic_time=monotonic_time)


def _loop_samples(rec):
    """(displacement, velocity, force, current) of one loop file [SI].

    With a velocity column the time is not needed (it may restart per block);
    without one the displacement is differentiated within each block of
    strictly increasing time.
    """
    import numpy as np

    if "velocity" in rec:
        v = rec["velocity"]
    elif "time" in rec:
        t, x = rec["time"], rec["displacement"]
        cuts = np.flatnonzero(np.diff(t) <= 0) + 1
        v = np.empty_like(x)
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, t.size]):
            if hi - lo < 3:
                raise DataFileError(f"{rec.source}: a block of increasing time at row {lo + 1} has "
                                    f"{hi - lo} sample(s); give a velocity column or longer blocks")
            v[lo:hi] = np.gradient(x[lo:hi], t[lo:hi])
    else:
        raise DataFileError(f"{rec.source}: needs a velocity column, or a time column to "
                            "differentiate the displacement")
    return rec["displacement"], v, rec["force"], rec["current"]


#: The lab's parameters -> the options that set them (its messages name the option).
_OPTIONS = {"min_step": "--min-step", "pre_window": "--pre-window", "settle_window": "--settle-window",
            "smooth": "--smooth", "damper": "--damper", "method": "--method", "confidence": "--confidence",
            "current_tolerance": "--current-tolerance"}


def _in_file(record, exc: Exception) -> DataFileError:
    from .._validate import renamed
    cols = ", ".join(f"{q} <- {h!r}" for q, h in record.headers.items())
    return DataFileError(f"{record.source} ({cols}): {renamed(str(exc), _OPTIONS)}")


class _Records:
    """Several loop files seen as one record (source, headers and length)."""

    def __init__(self, records):
        self.source = ", ".join(r.source for r in records)
        self.headers = records[0].headers
        self._n = sum(len(r) for r in records)

    def __len__(self) -> int:
        return self._n


def _ms(v):
    return "-" if v is None or v != v else f"{1e3 * v:.1f}"


def _response(args) -> int:
    # The lab (scipy.optimize, scipy.stats) loads only when the command runs,
    # so `mrsuspension --help` stays fast.
    import numpy as np

    from ..lab.response import analyze_response, plot_response
    from ..lab.synthetic import PAPER_FALL_T95, PAPER_RISE_T95, PAPER_STEP_CURRENTS

    plot_file(args.plot, "--plot")
    for opt in ("min_step", "pre_window"):
        if not getattr(args, opt) > 0:
            raise ParameterError(f"`--{opt.replace('_', '-')}` must be positive (got {getattr(args, opt):g})")
    if args.smooth < 0:
        raise ParameterError(f"`--smooth` must be non-negative [s] (got {args.smooth:g})")
    rec = _read(args, ("time", "force", "current"), ("displacement", "velocity"))
    span = float(rec["time"][-1] - rec["time"][0]) if len(rec) > 1 else 0.0
    if args.smooth > 0.1 * span:
        raise ParameterError(f"`--smooth` {args.smooth:g} s is more than a tenth of the record "
                             f"{rec.source} ({span:.4g} s); give a width of a few ms, e.g. 0.002")
    settle = parse_values(args.settle_window, "--settle-window")
    if len(settle) != 2 or not 0 <= settle[0] < settle[1]:
        raise ParameterError(f"`--settle-window` must be START,END with 0 <= START < END [s after each step], "
                             f"e.g. 0.1,0.25 (got {args.settle_window!r})")
    # Each step's two straight lines need 5 samples (analyze_response): refused here, not
    # reported as untimed steps.
    dt = float(np.median(np.diff(rec["time"]))) if len(rec) > 1 else 0.0
    if args.pre_window < 5 * dt:
        raise ParameterError(f"`--pre-window` {args.pre_window:g} s holds fewer than 5 samples of {rec.source} "
                             f"(one every {dt:.3g} s); give at least {5 * dt:.3g} s, e.g. 0.08")
    if settle[0] >= span:
        raise ParameterError(f"`--settle-window` starts {settle[0]:g} s after each step, beyond the record "
                             f"{rec.source} ({span:.4g} s); give seconds after the step, e.g. 0.1,0.25")
    damper = damper_option(args.damper, "--damper") if args.damper else None
    try:
        res = analyze_response(rec["time"], rec["force"], rec["current"],
                               rec.columns.get("displacement"), rec.columns.get("velocity"),
                               method=args.method, damper=damper, min_step=args.min_step,
                               pre_window=args.pre_window, settle_window=tuple(settle),
                               smooth=args.smooth)
    except ValueError as exc:
        raise _in_file(rec, exc) from None
    if args.plot:
        plot_response(res, args.plot)
    if args.json:
        out = res.to_dict()
        out["file"] = rec.source
        print(dump_json(out, indent=2))
        return 0 if res.success else 1
    paper = {("rise", 0.0, c): t for c, t in zip(PAPER_STEP_CURRENTS, PAPER_RISE_T95)}
    paper |= {("fall", c, 0.0): t for c, t in zip(PAPER_STEP_CURRENTS, PAPER_FALL_T95)}
    print(f"Damper response time: {rec.source}")
    print(f"  time from the command edge to 95 % of the steady-state change of force (paper "
          f"Section IV, after Koo et al. 2006);\n  velocity-dependent force removed by the "
          f"{res.method!r} method; t95 = d + T ln 20 of a fitted lag with dead time")
    for direction, table in (("rise", 1), ("fall", 2)):
        rows = res.table(direction)
        if not rows:
            continue
        print(f"\nTable {table}-style: coil current {'increase' if direction == 'rise' else 'decrease'}")
        head = [f"{s.from_current:g} to {s.to_current:g}" for s in rows]
        w = max(10, *(len(h) + 2 for h in head))
        line = lambda label, cells: print(f"  {label:<24}" + "".join(f"{c:>{w}}" for c in cells))
        line("coil current (A)", head)
        line("t95 (ms)", [_ms(s.t95) for s in rows])
        line("t63.2 (ms)", [_ms(s.t63) for s in rows])
        line("  timed by", [s.timing for s in rows])
        line("fit: dead time d (ms)", [_ms(s.delay) for s in rows])
        line("fit: time const T (ms)", [_ms(s.time_constant) for s in rows])
        line("t95 first crossing (ms)", [_ms(s.t95_crossing) for s in rows])
        line("t63.2 1st crossing (ms)", [_ms(s.t63_crossing) for s in rows])
        line("force change (N)", [f"{s.force_change:.0f}" if s.force_change == s.force_change
                                  else "-" for s in rows])
        ref = [paper.get((direction, round(s.from_current, 3), round(s.to_current, 3))) for s in rows]
        if any(r is not None for r in ref):
            line(f"paper Table {table} (ms)", [_ms(r) for r in ref])
        for s in rows:
            if not s.success or s.timing != "fit":
                print(f"  note: {s.message}")
    print(f"\nRecommended actuator model: {res.recommendation}")
    a = res.recommended
    print(f"  Actuator(delay={a.delay:.5g}, rise_time_constant={a.rise_time_constant:.5g}, "
          f"fall_time_constant={a.fall_time_constant:.5g})")
    if res.worst_case is None:
        print("Worst case (paper's reading): none, no step reached its t95")
    else:
        print(f"Worst case (paper's reading): transport delay {_ms(res.worst_case.delay)} ms "
              f"= longest measured t95")
    print(res.message)
    return 0 if res.success else 1


def _fit(args) -> int:
    from ..lab.identify import JOINT_PARAMETERS, fit_sigmoid, plot_loops
    from ..lab.io import save_damper

    output_file(args.save, "--save", (".json", ".toml"), inputs=args.files)
    plot_file(args.plot, "--plot")
    if not 0 < args.confidence < 1:
        raise ParameterError(f"`--confidence` must lie in (0, 1) (got {args.confidence:g})")
    if not args.current_tolerance > 0:
        raise ParameterError(f"`--current-tolerance` must be positive [A] (got {args.current_tolerance:g})")
    import numpy as np

    same_files(args.files, "FILE")
    records = [_read(args, ("displacement", "force", "current"), ("velocity", "time"), path=p,
                     monotonic_time=False) for p in args.files]
    parts = [_loop_samples(r) for r in records]
    x, v, force, current = (np.concatenate([p[k] for p in parts]) for k in range(4))
    rec = records[0] if len(records) == 1 else _Records(records)
    try:
        res = fit_sigmoid(x, v, force, current,
                          confidence=args.confidence, current_tolerance=args.current_tolerance)
    except ValueError as exc:
        raise _in_file(rec, exc) from None
    if args.save:
        save_damper(res.damper, args.save)
    if args.plot:
        plot_loops(res, args.plot)
    if args.json:
        out = res.to_dict()
        out["file"] = rec.source
        out["saved"] = args.save
        print(dump_json(out, indent=2))
        return 0 if res.success else 1
    table3 = {name: getattr(SigmoidDamper(), name) for name in JOINT_PARAMETERS}
    pct = round(100 * args.confidence)
    print(f"Sigmoid identification (Eq. 1-2): {rec.source}, {len(rec)} samples at "
          f"{', '.join(f'{g:g}' for g in res.groups)} A")
    print(f"Best: {res.best} -- {res.reason}\n")
    print(f"  {'param':<6}{'unit':<11}{'joint':>12}{f'{pct}% CI':>24}{'two-stage':>12}"
          f"{f'{pct}% CI':>24}{'Table 3':>10}")
    for name in JOINT_PARAMETERS:
        j, t = res.joint.estimates[name], res.two_stage.estimates[name]
        print(f"  {name:<6}{j.unit:<11}{j.value:>12.5g}{f'[{j.ci_low:.4g}, {j.ci_high:.4g}]':>24}"
              f"{t.value:>12.5g}{f'[{t.ci_low:.4g}, {t.ci_high:.4g}]':>24}{table3[name]:>10.5g}")
    print(f"\n  {'current (A)':<12}{'n':>6}{'NRMSE':>9}{'R^2':>9}   per-current Eq. 1 fit: "
          f"{'F0 (N)':>9}{'C0 (N s/m)':>12}{'a (s/m)':>10}{'k0 (1/s)':>10}{'f0 (N)':>8}")
    for q, c in zip(res.fit.quality, res.two_stage.per_current):
        e = c.estimates
        print(f"  {q['current']:<12.3g}{q['n']:>6d}{q['nrmse']:>9.4f}{q['r2']:>9.4f}   "
              f"{'':<23}{e['F0'].value:>9.4g}{e['C0'].value:>12.4g}{e['a'].value:>10.4g}"
              f"{e['k0'].value:>10.3g}{e['f0'].value:>8.3g}")
    fit = res.fit
    print(f"  all{'':<9}{len(rec):>6d}{fit.nrmse:>9.4f}{fit.r2:>9.4f}   (NRMSE = RMSE / force range)")
    print(f"  RMSE {fit.rmse:.4g} N; Eq. 1 fitted freely per current: {res.stage_one_rmse:.4g} N")
    print(f"\nResiduals: lag-1 autocorrelation {fit.rho1:.2f}"
          + (f"; MODEL MISMATCH -- {fit.message.split('; ', 1)[-1]}" if fit.mismatch
             else " (white: the intervals apply)"))
    if args.save:
        print(f"Saved the {res.best} model to {args.save} (use: --damper {args.save})")
    return 0 if res.success else 1
