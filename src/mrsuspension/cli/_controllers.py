"""The controller options shared by ``simulate``, ``reproduce``, ``runtime`` and ``export``:
``--param NAME=VALUE``, ``--controller-file FILE.toml``, ``--current-file`` and ``--law-module``,
all validated through :mod:`mrsuspension.control.registry` before any run."""
from __future__ import annotations

from pathlib import Path

from ..control.registry import (controller_class, make_controller, read_controller_file,
                                parse_param)
from ..errors import ParameterError

__all__ = ["add_controller_args", "ControllerChoice", "controller_choices", "current_file_limit",
           "check_horizon", "warn_unread_preview", "check_design_delay_used", "check_file_settings_used",
           "warn_file_settings_unread"]


def add_controller_args(p, *, current_file: bool = True, law_module: bool = True) -> None:
    """Add ``--param`` / ``--controller-file`` (and ``--current-file``, ``--law-module``) to a parser.

    ``--law-module`` is imported by :func:`mrsuspension.cli.main` before the
    command runs (:func:`mrsuspension.control.registry.load_law_module`), so
    the laws and controllers it registers are known to every option."""
    if law_module:
        p.add_argument("--law-module", action="append", default=[], metavar="FILE.py|MODULE",
                       help="a Python file or importable module that registers laws and controllers "
                            "(mrsuspension.control.register_law / register_controller) on import; "
                            "repeatable. Its controllers are then names for --controller and "
                            "--controller-file and run on both engines (a compiled law: on the kernel)")
    p.add_argument("--param", action="append", default=[], metavar="[CONTROLLER.]NAME=VALUE",
                   help="a controller parameter, repeatable (e.g. --param sky_damping=3000 or "
                        "--param pred_lqr.r=1e-7); without a prefix it applies to every --controller "
                        "entry that has the parameter, with a prefix to that controller or to a "
                        "--controller-file by its file stem. VALUE is JSON (numbers, lists, true)")
    p.add_argument("--controller-file", action="append", default=[], metavar="FILE.toml",
                   help="a controller with its parameters from a TOML file (controller = NAME, "
                        "[params]); repeatable, adds to --controller")
    if current_file:
        p.add_argument("--current-file", default=None, metavar="FILE.csv",
                       help="for --controller open_loop: the commanded current, columns time,current "
                            "(one row per controller sample, before the delay)")


class ControllerChoice:
    """One controller of the command line: its name, label and parameters; for a
    controller file its path (``source``) and its validated top-level ``delay_ms`` /
    ``layout`` (``settings``, what ``export`` builds the law for)."""

    def __init__(self, name: str, params: dict, label: str, source: str | None = None,
                 settings: dict | None = None):
        self.name, self.params, self.label, self.source = name, params, label, source
        self.settings = settings or {}

    def build(self, **extra):
        """The controller, with ``extra`` parameters where the controller has them."""
        valid = _fields(self.name)
        kw = {k: v for k, v in extra.items() if k in valid}
        kw.update(self.params)
        return make_controller(self.name, **kw)


def _fields(name: str) -> set[str]:
    import dataclasses
    cls = controller_class(name)
    return {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()


def controller_choices(names: list[str], args) -> list[ControllerChoice]:
    """The controllers of ``--controller`` plus ``--controller-file``, with
    ``--param`` applied; every name and parameter checked (one ParameterError
    naming the option) before anything runs."""
    choices = [ControllerChoice(n, {}, n) for n in names]
    for f in getattr(args, "controller_file", []) or []:
        if not Path(f).is_file():
            raise ParameterError(f"`--controller-file` {f!r} is not a file")
        name, params, settings = read_controller_file(f)
        choices.append(ControllerChoice(name, params, Path(f).stem, source=str(f), settings=settings))
    for text in getattr(args, "param", []) or []:
        key, value = parse_param(text)
        target, dot, pname = key.rpartition(".")
        hit = False
        for c in choices:
            # Unprefixed: the --controller entries; a file's controller by its label (file stem).
            if (dot and target not in (c.name, c.label)) or (not dot and c.source is not None):
                continue
            if pname in _fields(c.name):
                c.params[pname] = value
                hit = True
        if not hit:
            listed = ", ".join(c.label for c in choices) or "(none)"
            raise ParameterError(f"`--param {text}`: no listed controller ({listed}) has a parameter "
                                 f"{pname!r}")
    cf = getattr(args, "current_file", None)
    if cf is not None:
        if not any(c.name == "open_loop" for c in choices):
            raise ParameterError("`--current-file` is for --controller open_loop; add it to --controller")
        if not Path(cf).is_file():
            raise ParameterError(f"`--current-file` {cf!r} is not a file")
        ol = _current_file(cf, args)
        for c in choices:
            if c.name == "open_loop":
                c.params.setdefault("currents", ol.currents)
                c.params.setdefault("sample_time", ol.sample_time)
    for c in choices:
        if c.name == "open_loop" and "currents" not in c.params:
            if not hasattr(args, "current_file"):       # runtime, export: no --current-file option
                raise ParameterError("--controller open_loop replays a recorded current in the simulator only "
                                     "(simulate --current-file); the runtime and export run feedback laws: "
                                     "choose another controller")
            raise ParameterError("--controller open_loop needs --current-file FILE.csv (columns time,current)")
        if c.name == "python":
            raise ParameterError("the `python` controller takes a callable; use it from the API "
                                 "(mrsuspension.control.PythonLaw)")
        c.build()  # validates the parameters now, before any run
    return choices


def _current_file(path, args):
    """The :class:`~mrsuspension.control.OpenLoop` of ``--current-file``, checked against the
    run's ``--control-dt`` and ``--t-end`` (when the command has them); errors name the option."""
    from ..control import OpenLoop
    from ..control.openloop import read_current_file
    from ._args import naming
    with naming("--current-file"):
        t, currents = read_current_file(path)      # read once: its times are checked below
        ol = OpenLoop.from_samples(t, currents, where=path)
    if abs(t[0]) > 1e-9:
        raise ParameterError(f"`--current-file` {str(path)!r} starts at t = {t[0]:g} s; it must start at 0 "
                             "(one row per controller sample from t = 0)")
    control_dt, t_end = getattr(args, "control_dt", None), getattr(args, "t_end", None)
    if control_dt is None or t_end is None:
        return ol
    if ol.sample_time is not None and abs(ol.sample_time - control_dt) > 1e-9 * control_dt + 1e-12:
        raise ParameterError(f"`--current-file` {str(path)!r} is sampled every {ol.sample_time:g} s; run it "
                             f"with --control-dt {ol.sample_time:g} (got {control_dt:g} s)")
    need = int(round(t_end / control_dt)) + 1
    if len(ol.currents) < need:
        raise ParameterError(f"`--current-file` {str(path)!r} holds {len(ol.currents)} samples; the run needs "
                             f"{need} (one per controller sample up to --t-end {t_end:g} s): extend the "
                             "file or shorten --t-end")
    return ol


def current_file_limit(choices, damper, args) -> None:
    """Refuse ``--current-file`` currents above ``damper.max_current`` [A] (the plant's damper)."""
    if not getattr(args, "current_file", None):
        return
    top = max((max(c.params.get("currents") or (0.0,)) for c in choices if c.name == "open_loop"), default=0.0)
    if top > damper.max_current + 1e-12:
        raise ParameterError(f"`--current-file` {args.current_file!r} reaches {top:g} A, above the damper's "
                             f"max_current {damper.max_current:g} A" + (" (--damper)" if args.damper else "")
                             + "; scale the currents down")


def check_horizon(ctrl, delay: float, dt: float, dt_option: str, delay_option: str = "--delay-ms") -> None:
    """Refuse a predictive law whose horizon (its ``horizon`` parameter, else the actuator
    delay ``delay`` [s]) is more controller samples of ``dt`` [s] than its ring holds,
    naming the options (the law's own message names ``control_dt`` and ``horizon``)."""
    law = ctrl if hasattr(ctrl, "horizon_samples") else getattr(ctrl, "controller", None)   # or PerCorner's
    if not hasattr(law, "horizon_samples"):
        return
    from ..control.predict import PRED_RING
    horizon = getattr(law, "horizon", None)
    tau = delay if horizon is None else horizon
    n = round(tau / dt)
    if n > PRED_RING:
        source = (f"`{delay_option}` {1000 * tau:g} ms" if horizon is None else
                  f"the law's `horizon` parameter {horizon:g} s (--param or --controller-file)")
        shown = f"{n:.4g}" if n >= 1e6 else str(int(n))
        raise ParameterError(f"{source} is {shown} controller samples of `{dt_option}` {dt:g} s; the prediction "
                             f"horizon of `{getattr(law, 'name', type(law).__name__)}` holds at "
                             f"most {PRED_RING}: give a coarser {dt_option} (at least {tau / PRED_RING:.3g} s) "
                             f"or a shorter {'delay' if horizon is None else 'horizon'}")


def warn_unread_preview(names, option: str) -> None:
    """One warning line naming ``option`` when none of the controllers ``names`` reads a
    preview window: the package's own laws read one only when predictor-based (pred_*,
    mpc); a law of a ``--law-module`` may read it (no warning then)."""
    import warnings

    names = list(dict.fromkeys(names))
    own = [n for n in names if controller_class(n).__module__.startswith("mrsuspension.")]
    if names and len(own) == len(names) and not any(controller_class(n).reads_preview for n in own):
        warnings.warn(f"`{option}` is ignored: {', '.join(own)} read{'s' if len(own) == 1 else ''} no preview "
                      "window (only the predictor-based laws do: pred_lqr, pred_skyhook, pred_sh_add, mpc)")


def check_design_delay_used(choices, args, shown=None) -> None:
    """Refuse ``--design-delay-ms`` when no listed controller takes it (a law with a
    ``design_delay`` parameter that its ``--param``/file does not set already): it was
    ignored, each of its values running the same scenario again."""
    if getattr(args, "design_delay_ms", None) is None:
        return
    if not any("design_delay" in _fields(c.name) and "design_delay" not in c.params for c in choices):
        names = ", ".join(shown if shown is not None else [c.label for c in choices]) or "(none)"
        raise ParameterError(f"`--design-delay-ms` is the design delay of dd_smc, smc, smith and dd_smc_comfort; "
                             f"no listed controller ({names}) takes it: drop it or add one of them")


def check_file_settings_used(choices, args) -> None:
    """Refuse a controller file's ``layout`` or ``delay_ms`` (what ``export`` builds the law
    for) that the simulator's own options contradict: ``--layout`` and ``--delay-ms`` (or
    ``--design-delay-ms``) set them here, and the file's value was silently ignored."""
    from ._args import parse_values
    delays = parse_values(args.delay_ms, "--delay-ms")
    design = None if args.design_delay_ms is None else parse_values(args.design_delay_ms, "--design-delay-ms")
    for c in choices:
        if c.source is None:
            continue
        given = c.settings
        layout = given.get("layout", args.layout)
        if layout != args.layout:
            raise ParameterError(f"controller file {c.source}: `layout` = {layout!r}, but this run's `--layout` is "
                                 f"{args.layout!r} (the simulator takes the layout from its option): give "
                                 f"--layout {layout} or remove `layout` from the file")
        d, target = given.get("delay_ms"), delays if design is None else design
        if d is not None and not (len(target) == 1 and abs(target[0] - d) <= 1e-9 * max(1.0, d)):
            option = "--delay-ms" if design is None else "--design-delay-ms"
            raise ParameterError(f"controller file {c.source}: `delay_ms` = {d:g}, but this run's `{option}` is "
                                 f"{getattr(args, option[2:].replace('-', '_'))} (the simulator takes the delay "
                                 f"from its options): give {option} {d:g} or remove `delay_ms` from the file")


def warn_file_settings_unread(choices, command: str, why: str) -> None:
    """One warning line per controller file that gives ``delay_ms`` or ``layout`` (what
    ``export`` builds the law for) to ``command``, which cannot use them (``why``): only
    the file's ``[params]`` are read there. Not refused: the same file serves ``export``."""
    import warnings
    for c in choices:
        given = c.settings
        if given:
            keys = " and ".join(f"`{k}` = {v:g}" if k == "delay_ms" else f"`{k}` = {v!r}"
                                for k, v in given.items())
            warnings.warn(f"controller file {c.source}: {keys} {'is' if len(given) == 1 else 'are'} not used by "
                          f"`{command}`, {why}; only its [params] are (the keys are for export)")
