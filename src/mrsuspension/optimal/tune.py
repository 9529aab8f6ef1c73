"""Multi-objective tuning of a registered controller's parameters (NSGA-II).

The genetic algorithm is optuna's NSGA-II sampler (Deb et al., "A fast and
elitist multiobjective genetic algorithm: NSGA-II", IEEE TEC 2002; Akiba et
al., "Optuna", KDD 2019). One generation is one batch: every candidate of
the generation on every *training* road is one scenario of one call of the
batched engine (the compiled kernel by default), in process or split into
chunks on the dask cluster of :mod:`mrsuspension.sweep`. The objectives are
the mean over the training roads of each metric divided by the passive
car's on the same road (1 = as passive, lower is better). The Pareto front
of the training objectives is then simulated on the *test* roads, which the
search never saw, and the chosen point (the front's minimum of a weighted
sum of the training objectives) is written as a ``--controller-file`` TOML.

The trials live in an optuna RDB storage (SQLite file ``tune.db`` in the
output directory), so an interrupted tuning resumes where it stopped: the
finished generations are kept, an unfinished one is marked failed and run
again.
"""
from __future__ import annotations

from .._files import write_text as _write_text

import math
import sys
import time
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._validate import plausible_speed
from ..errors import ParameterError

__all__ = ["RoadCase", "TuneSpec", "TuneResult", "load_tune_file", "parse_tune", "tune",
           "evaluate_batch", "parameter_bounds", "OBJECTIVES", "write_controller_file"]

#: Objective name -> engine summary key (SI): comfort, road holding, stroke.
OBJECTIVES = {"body_acc": "body_acc_rms", "tire_load": "tire_load_rms", "deflection": "deflection_rms",
              "tire_deflection": "tire_deflection_rms"}

_SCALES = ("log", "linear")


@dataclass(frozen=True)
class RoadCase:
    """One road of a training or test set: ``spec`` as ``simulate --road``, speed [m/s], seed."""

    spec: str
    speed: float | None
    seed: int

    def build(self):
        from ..roads import make_road
        return make_road(self.spec, speed=self.speed, seed=self.seed)

    def label(self) -> str:
        sp = "default" if self.speed is None else f"{self.speed:g} m/s"
        return f"{self.spec} {sp} seed {self.seed}"


@dataclass(frozen=True)
class TuneSpec:
    """A tuning problem (from a tune file, :func:`load_tune_file`).

    Attributes
    ----------
    controller : str
        Registered controller name.
    bounds : dict name -> (lo, hi, "log" | "linear")
        Searched parameters (the class's ``TUNABLE`` overridden by the file).
    fixed : dict
        Parameters held at a value.
    objectives : tuple of str
        Keys of :data:`OBJECTIVES`.
    training, test : tuple of RoadCase
    generations, population : int
    t_end, dt, control_dt, delay : float
        Record length, plant step, controller sample, actuator delay [s].
    layout : {"parallel", "replace"}
    seed : int
        Seed of the sampler.
    choose : dict objective -> weight
        Weights of the training objectives for the chosen point.
    engine : {"numba", "numpy"}
    """

    controller: str
    bounds: dict
    fixed: dict
    objectives: tuple
    training: tuple
    test: tuple
    generations: int = 30
    population: int = 32
    t_end: float = 10.0
    dt: float = 1e-4
    control_dt: float = 1e-3
    delay: float = 0.028
    layout: str = "replace"
    seed: int = 0
    choose: dict = field(default_factory=dict)
    engine: str | None = None

    def __post_init__(self) -> None:
        from .._validate import renamed
        from ..simulate.scenario import make_grid
        try:        # the grid every generation runs on, checked before the first
            make_grid(self.t_end, self.dt, self.control_dt, 1, exact=True)
        except ParameterError as exc:
            raise ParameterError(renamed(str(exc), {k: f"run.{k}" for k in ("t_end", "dt", "control_dt")})) \
                from None

    @property
    def plant_steps_per_generation(self) -> int:
        return self.population * len(self.training) * int(round(self.t_end / self.dt))


def parameter_bounds(controller: str, overrides: Mapping[str, Any] | None = None) -> tuple[dict, dict]:
    """(bounds, fixed) of ``controller``: its class's ``TUNABLE`` with the file's overrides.

    An override is ``[lo, hi]``, ``[lo, hi, "log"|"linear"]`` (searched) or a
    number (fixed).
    """
    from ..control import controller_class
    cls = controller_class(controller)
    import dataclasses
    fields_ = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
    bounds = {k: tuple(v) for k, v in dict(getattr(cls, "TUNABLE", {}) or {}).items()}
    fixed: dict = {}
    for name, v in dict(overrides or {}).items():
        if dataclasses.is_dataclass(cls) and name not in fields_:
            raise ParameterError(f"tune file: controller {controller!r} has no parameter {name!r}; "
                                 f"its parameters: {', '.join(sorted(fields_)) or '(none)'}")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            fixed[name] = float(v)
            bounds.pop(name, None)
            continue
        if not isinstance(v, (list, tuple)) or len(v) not in (2, 3):
            raise ParameterError(f"tune file: `params.{name}` must be [lo, hi], [lo, hi, \"log\"] or a "
                                 f"number (got {v!r})")
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v[:2]):
            raise ParameterError(f"tune file: `params.{name}` bounds must be numbers [lo, hi] (got {v!r})")
        lo, hi = float(v[0]), float(v[1])
        scale = v[2] if len(v) == 3 else "linear"
        bounds[name] = (lo, hi, scale)
    for name, (lo, hi, scale) in bounds.items():
        if scale not in _SCALES:
            raise ParameterError(f"`params.{name}`: scale must be 'log' or 'linear' (got {scale!r})")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"`params.{name}`: bounds must be finite with lo < hi (got {lo!r}, {hi!r})")
        if scale == "log" and lo <= 0:
            raise ParameterError(f"`params.{name}`: a log scale needs lo > 0 (got {lo!r})")
    if not bounds:
        raise ParameterError(f"controller {controller!r} declares no TUNABLE parameters; give "
                             "bounds in the tune file's [params], e.g. sky_damping = [100, 20000, \"log\"]")
    return bounds, fixed


def _roads(section: Mapping, where: str, source: str = "tune file") -> tuple:
    if not isinstance(section, Mapping):
        raise ParameterError(f"{source}: `{where}` must be a table (got {type(section).__name__})")
    allowed = {"roads", "speeds", "seeds", "bump"}
    extra = sorted(set(section) - allowed)
    if extra:
        raise ParameterError(f"{source}: unknown key `{where}.{extra[0]}`; known: {', '.join(sorted(allowed))}")
    roads = section.get("roads", [])
    speeds = section.get("speeds", [None])
    seeds = section.get("seeds", [0])
    bump = section.get("bump", False)
    if isinstance(roads, str):
        roads = [roads]
    if not isinstance(roads, list) or not all(isinstance(r, str) for r in roads):
        raise ParameterError(f"{source}: `{where}.roads` must be a list of road names, e.g. [\"iso-B\"] "
                             f"(got {roads!r})")
    if "speeds" in section and (not isinstance(speeds, list) or not speeds or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in speeds)):
        raise ParameterError(f"{source}: `{where}.speeds` must be a list of positive speeds in m/s, e.g. [20.0] "
                             f"(got {speeds!r})")
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                              for s in seeds):
        raise ParameterError(f"{source}: `{where}.seeds` must be a list of non-negative integers")
    if not isinstance(bump, bool):
        raise ParameterError(f"{source}: `{where}.bump` must be true or false (got {bump!r})")
    for v in speeds if "speeds" in section else ():
        try:
            plausible_speed(f"{where}.speeds", v)
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None
    cases = [RoadCase(r, None if s is None else float(s), int(seed))
             for r in roads for s in speeds for seed in seeds]
    if bump:
        cases.append(RoadCase("bump", None, 0))
    built = {}
    for c in cases:
        r = c.build()  # validates the spec and speed now
        if r in built:
            raise ParameterError(f"{source}: `{where}` lists one road twice ({built[r].label()} and "
                                 f"{c.label()}); each road once (a repeat would weigh it double)")
        built[r] = c
    if not cases:
        raise ParameterError(f"{source}: `{where}` has no roads; give roads = [\"iso-B\"] or bump = true")
    return tuple(cases)


def parse_tune(data: Mapping, *, source: str = "<tune>") -> TuneSpec:
    """Validate a tune document (the TOML of :func:`load_tune_file`)."""
    from ..control import closed_loop_names
    allowed = {"controller", "params", "objectives", "training", "test", "run", "choose"}
    extra = sorted(set(data) - allowed)
    if extra:
        raise ParameterError(f"{source}: unknown key {extra[0]!r}; known: {', '.join(sorted(allowed))}")
    name = data.get("controller")
    if name not in closed_loop_names():
        raise ParameterError(f"{source}: `controller` must name a registered closed-loop controller "
                             f"(got {name!r})")
    bounds, fixed = parameter_bounds(name, data.get("params", {}))
    objectives = tuple(data.get("objectives", ("body_acc", "tire_load", "deflection")))
    bad = [o for o in objectives if o not in OBJECTIVES]
    if bad or not objectives:
        raise ParameterError(f"{source}: `objectives` must be names among {', '.join(OBJECTIVES)} "
                             f"(got {list(objectives)})")
    if len(set(objectives)) < len(objectives):
        twice = next(o for o in objectives if objectives.count(o) > 1)
        raise ParameterError(f"{source}: `objectives` names {twice!r} twice (got {list(objectives)}); "
                             "list each objective once")
    run = dict(data.get("run", {}))
    known_run = {"generations", "population", "t_end", "dt", "control_dt", "delay_ms", "layout", "seed",
                 "engine"}
    extra = sorted(set(run) - known_run)
    if extra:
        raise ParameterError(f"{source}: unknown key `run.{extra[0]}`; known: {', '.join(sorted(known_run))}")
    for k in ("generations", "population"):
        v = run.get(k, 30 if k == "generations" else 32)
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == "generations" else 2):
            raise ParameterError(f"{source}: `run.{k}` must be a positive integer (population >= 2) (got {v!r})")
    layout = run.get("layout", "replace")
    if layout not in ("parallel", "replace"):
        raise ParameterError(f"{source}: `run.layout` must be 'parallel' or 'replace' (got {layout!r})")
    choose = dict(data.get("choose", {}))
    bad = [k for k in choose if k not in objectives]
    if bad:
        raise ParameterError(f"{source}: `choose.{bad[0]}` is not one of the objectives {list(objectives)}")
    if any(not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0) for v in choose.values()):
        raise ParameterError(f"{source}: `choose` weights must be non-negative numbers")
    if choose and not any(v > 0 for v in choose.values()) and set(choose) == set(objectives):
        raise ParameterError(f"{source}: every `choose` weight is 0; give at least one objective a "
                             "positive weight (the chosen point would be arbitrary)")
    engine = run.get("engine")
    if engine not in (None, "numba", "numpy"):
        raise ParameterError(f"{source}: `run.engine` must be 'numba' or 'numpy' (got {engine!r})")
    for k, default in (("t_end", 10.0), ("dt", 1e-4), ("control_dt", 1e-3)):
        v = run.get(k, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ParameterError(f"{source}: `run.{k}` must be a positive number in s (got {v!r})")
    if float(run.get("dt", 1e-4)) > float(run.get("control_dt", 1e-3)):
        raise ParameterError(f"{source}: `run.dt` ({run.get('dt')!r} s) must not exceed `run.control_dt` "
                             f"({run.get('control_dt', 1e-3)!r} s); the plant steps within a controller sample")
    if float(run.get("t_end", 10.0)) < float(run.get("control_dt", 1e-3)):
        raise ParameterError(f"{source}: `run.t_end` ({run.get('t_end')!r} s) must cover at least one controller "
                             f"sample (`run.control_dt` = {run.get('control_dt', 1e-3)!r} s)")
    seed = run.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 32:
        raise ParameterError(f"{source}: `run.seed` must be an integer in [0, 2**32) (got {seed!r})")
    delay_ms = run.get("delay_ms", 28.0)
    if isinstance(delay_ms, bool) or not isinstance(delay_ms, (int, float)) \
            or not (math.isfinite(delay_ms) and 0 <= delay_ms <= 100):
        raise ParameterError(f"{source}: `run.delay_ms` must lie in [0, 100] ms (got {delay_ms!r})")
    delay_ms = float(delay_ms)
    spec = TuneSpec(controller=name, bounds=bounds, fixed=fixed, objectives=objectives,
                    training=_roads(data.get("training", {}), "training", source),
                    test=_roads(data.get("test", {}), "test", source),
                    generations=int(run.get("generations", 30)), population=int(run.get("population", 32)),
                    t_end=float(run.get("t_end", 10.0)), dt=float(run.get("dt", 1e-4)),
                    control_dt=float(run.get("control_dt", 1e-3)), delay=delay_ms / 1000.0,
                    layout=layout, seed=int(run.get("seed", 0)),
                    choose={o: float(choose.get(o, 1.0)) for o in objectives}, engine=engine)
    # Compared as the roads they build, so that spellings of one road (a name's case, the
    # default ISO method written out, the default speed given, a seed a bump ignores) count as one.
    train_roads = {}
    for c in spec.training:
        train_roads.setdefault(c.build(), c)
    overlap = [(train_roads[r], c) for c in spec.test if (r := c.build()) in train_roads]
    if overlap:
        pairs = "; ".join(f"test {t.label()} = training {tr.label()}" for tr, t in overlap[:2])
        raise ParameterError(f"{source}: the test roads repeat training roads ({pairs}); "
                             "report on roads the tuning never saw")
    return spec


def load_tune_file(path) -> TuneSpec:
    """Read and validate a tune TOML file (see ``examples/tune_pred_lqr.toml``)."""
    from .._files import read_text, require_file
    path = require_file(path, "tune file")      # a directory is named as one, not "Is a directory"
    try:
        data = tomllib.loads(read_text(path, "tune file"))
    except FileNotFoundError:
        raise
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    return parse_tune(data, source=str(path))


def _scenario(spec_controller: str, params: Mapping, road: RoadCase, delay: float, layout: str):
    from ..control import make_controller
    from ..params import Actuator
    from ..simulate import Scenario
    ctrl = make_controller(spec_controller, **params)
    if hasattr(ctrl, "design_delay") and "design_delay" not in params:
        ctrl = replace(ctrl, design_delay=delay)
    return Scenario(controller=ctrl, road=road.build(), passive_damping=layout == "parallel",
                    actuator=Actuator(delay=delay, max_delay=max(0.1, delay + 0.01)))


def evaluate_batch(controller: str, candidates: Sequence[Mapping], roads: Sequence[RoadCase], *,
                   t_end: float, dt: float, control_dt: float, delay: float, layout: str,
                   engine: str, metrics: Sequence[str], numba_threads: int | None = None) -> dict:
    """Simulate every candidate on every road in one batch (one dask task on a cluster).

    Returns
    -------
    dict
        ``values`` (n_candidates, n_roads, n_metrics) of the engine summary
        (``metrics`` keys, SI), ``status`` (n_candidates, n_roads), ``plant_steps``, ``elapsed_s``.
    """
    from ..simulate import simulate
    t0 = time.perf_counter()
    if engine == "numba" and numba_threads is not None:
        import numba
        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    scs = [_scenario(controller, c, r, delay, layout) for c in candidates for r in roads]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate(scs, t_end=t_end, dt=dt, control_dt=control_dt, record=False, engine=engine)
    vals = np.stack([np.asarray(res.summary[m]) for m in metrics], axis=-1)
    n_c, n_r = len(candidates), len(roads)
    return {"values": vals.reshape(n_c, n_r, len(metrics)),
            "status": np.asarray(res.status, dtype=object).reshape(n_c, n_r),
            "plant_steps": len(scs) * int(round(t_end / dt)), "elapsed_s": time.perf_counter() - t0}


@dataclass(frozen=True)
class TuneResult:
    """What a tuning run found.

    Attributes
    ----------
    success : bool
    status, message : str
    chosen : dict
        The chosen parameters (searched and fixed).
    chosen_train, chosen_test : dict
        Objectives of the chosen point on the training and the test roads.
    front : list of dict
        Pareto front on the training roads: ``params``, ``train`` and ``test`` objectives.
    n_trials, n_generations, n_resumed : int
    plant_steps : int
        Plant steps simulated in this session (tuning and test).
    elapsed_s, plant_steps_per_s : float
    controller_file : Path
    """

    success: bool
    status: str
    message: str
    chosen: dict
    chosen_train: dict
    chosen_test: dict
    front: list
    n_trials: int
    n_generations: int
    n_resumed: int
    plant_steps: int
    elapsed_s: float
    plant_steps_per_s: float
    controller_file: Path | None
    executor: str

    def to_dict(self) -> dict:
        return {"success": self.success, "status": self.status, "message": self.message,
                "chosen": self.chosen, "chosen_train": self.chosen_train, "chosen_test": self.chosen_test,
                "front": self.front, "n_trials": self.n_trials, "n_generations": self.n_generations,
                "n_resumed_generations": self.n_resumed, "plant_steps": self.plant_steps,
                "elapsed_s": self.elapsed_s, "plant_steps_per_s": self.plant_steps_per_s,
                "controller_file": None if self.controller_file is None else str(self.controller_file),
                "executor": self.executor}


def write_controller_file(path, controller: str, params: Mapping, source: Mapping | None = None) -> Path:
    """A ``--controller-file`` TOML: ``controller``, ``[params]`` and an optional ``[source]``."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v))
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'
    lines = [f'controller = "{controller}"', "", "[params]"]
    lines += [f"{k} = {val(v)}" for k, v in params.items()]
    if source:
        lines += ["", "[source]"] + [f"{k} = {val(v)}" for k, v in source.items()]
    path = Path(path)
    _write_text(path, "\n".join(lines) + "\n")
    return path


class _Progress:
    """Generations done, plant steps per second and ETA on stderr."""

    def __init__(self, total: int, done: int, stream, steps_per_gen: int):
        self.total, self.done0, self.stream, self.spg = total, done, stream, steps_per_gen
        self.t0 = time.monotonic()

    def line(self, done: int, best: str = "") -> str:
        from ..sweep.runner import _duration
        ran = done - self.done0
        dt = time.monotonic() - self.t0
        rate = ran / dt if dt > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.inf
        return (f"tune: generation {done}/{self.total}, {ran * self.spg / dt if dt > 0 else 0:.3g} plant "
                f"steps/s, ETA {_duration(eta) if done < self.total else '0s'}{best}")

    def emit(self, done: int, best: str = "") -> None:
        if self.stream is not None:
            self.stream.write(self.line(done, best) + "\n")
            self.stream.flush()


def _suggest(trial, bounds: Mapping) -> dict:
    return {k: trial.suggest_float(k, lo, hi, log=scale == "log") for k, (lo, hi, scale) in bounds.items()}


def tune(spec: TuneSpec, out, *, scheduler: str | None = None, evaluate: Callable | None = None,
         progress=sys.stderr, chunks: int | None = None, storage=None) -> TuneResult:
    """Run (or resume) NSGA-II tuning of ``spec`` into the directory ``out``.

    Parameters
    ----------
    spec : TuneSpec
    out : path
        Directory: ``tune.db`` (optuna storage), ``pareto.json``, ``chosen.toml``.
    scheduler : str, optional
        Address of a dask scheduler (``tcp://host:8786``): each generation's
        batch is cut into ``chunks`` tasks (default: one per worker thread).
    evaluate : callable, optional
        ``evaluate(list of param dicts, roads) -> (n, n_objectives)`` objective
        matrix replacing the simulator (for tests of the search itself).
    progress : text stream or None
    storage : optuna storage or URL, optional
        Default: the SQLite file ``out/tune.db`` (what makes a run resumable).

    Returns
    -------
    TuneResult
    """
    import optuna
    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    engine = spec.engine
    if engine is None:
        from ..simulate import kernel_available
        engine = "numba" if kernel_available() else "numpy"
    metrics = [OBJECTIVES[o] for o in spec.objectives]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if storage is None:
        storage = optuna.storages.RDBStorage(f"sqlite:///{(out / 'tune.db').resolve()}")
    study = optuna.create_study(study_name="tune", storage=storage, sampler=_generation_sampler(spec, 0),
                                directions=["minimize"] * len(metrics), load_if_exists=True)
    signature = {"controller": spec.controller, "objectives": list(spec.objectives),
                 "bounds": {k: list(v) for k, v in spec.bounds.items()},
                 "training": [c.label() for c in spec.training], "population": spec.population,
                 # what a trial's objectives depend on: resuming with another record length, step,
                 # delay, layout or fixed parameter mixed trials of two problems in one front
                 "t_end": spec.t_end, "dt": spec.dt, "control_dt": spec.control_dt, "delay": spec.delay,
                 "layout": spec.layout, "fixed": dict(spec.fixed), "seed": spec.seed}
    old = study.user_attrs.get("signature")
    if old is None:
        study.set_user_attr("signature", signature)
    elif any(old.get(k, v) != v for k, v in signature.items()):     # a key a database lacks: not compared
        diff = next(k for k, v in signature.items() if old.get(k, v) != v)
        raise ParameterError(f"`--out` {out} holds a tuning of another problem ({old['controller']}, "
                             f"{old['objectives']}; its {diff} was {old[diff]!r}, now {signature[diff]!r}); "
                             "use a new directory")
    # Each generation is recorded (one write, before its trials are told): the generations
    # done and the generation's objectives. Each generation asks its candidates of a sampler
    # of its own, seeded from (seed, generation) (_generation_sampler), so a resumed run asks
    # the very candidates an uninterrupted run would; a generation with failed (diverged)
    # trials still counts as done, and a run stopped between the record and the last tell has
    # those tells finished from it. A database without the record falls back to counting trials.
    saved = study.user_attrs.get("progress")
    if saved is not None and "rng" in saved:
        raise ParameterError(f"`--out` {out}: tune.db was written by an earlier version, whose sampler "
                             "state cannot be resumed by this one; use a new directory")
    running = {t.number for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))}
    if saved is None:
        complete = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
        done_gens = len(complete) // spec.population
    else:
        try:
            done_gens = int(saved["generations"])
            pending = [(int(n), None if v is None else [float(x) for x in v])
                       for n, v in saved["tell"] if int(n) in running]
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ParameterError(f"`--out` {out}: the progress record kept in tune.db is damaged "
                                 f"({type(exc).__name__}); it cannot be resumed exactly -- use a new "
                                 "directory") from None
        for n, v in pending:
            if v is None:
                study.tell(n, state=optuna.trial.TrialState.FAIL)
            else:
                study.tell(n, v)
            running.discard(n)
    # An interrupted generation: its unfinished trials are failed and the generation runs again.
    for n in sorted(running):
        study.tell(n, state=optuna.trial.TrialState.FAIL)
    n_resumed = done_gens

    client, executor = None, "in-process"
    if scheduler is not None and evaluate is None:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - the extra is installed in CI
            raise ParameterError("`--scheduler` needs dask.distributed: pip install 'mrsuspension[distributed]'") from None
        client = Client(scheduler)
        executor = f"dask cluster at {scheduler}"
    steps = 0
    reference = None

    def run_batch(candidates: list, roads: Sequence[RoadCase]) -> tuple[np.ndarray, np.ndarray]:
        nonlocal steps
        kw = dict(t_end=spec.t_end, dt=spec.dt, control_dt=spec.control_dt, delay=spec.delay,
                  layout=spec.layout, engine=engine, metrics=metrics)
        if client is None:
            parts = [evaluate_batch(spec.controller, candidates, roads, **kw)]
        else:
            n = chunks or max(1, sum(client.nthreads().values()))
            groups = [g for g in np.array_split(np.arange(len(candidates)), min(n, len(candidates))) if g.size]
            futs = [client.submit(evaluate_batch, spec.controller, [candidates[i] for i in g], list(roads),
                                  pure=False, **kw) for g in groups]
            parts = client.gather(futs)
        steps += sum(p["plant_steps"] for p in parts)
        return (np.concatenate([p["values"] for p in parts]), np.concatenate([p["status"] for p in parts]))

    def objectives_of(values: np.ndarray, status: np.ndarray, ref: np.ndarray) -> np.ndarray:
        rel = values / ref[None, :, :]
        rel = np.where((status == "ok")[..., None], rel, np.inf)
        return rel.mean(axis=1)

    try:
        if evaluate is None:
            from ..control import make_controller  # noqa: F401 - fail early on a bad registry
            # The passive car on every road: the objectives' unit.
            ref_v, ref_s = evaluate_passive(spec, engine, metrics)
            steps += len(spec.training + spec.test) * int(round(spec.t_end / spec.dt))
            reference = ref_v
        prog = _Progress(spec.generations, done_gens, progress, spec.plant_steps_per_generation)
        for g in range(done_gens, spec.generations):
            study = optuna.load_study(study_name="tune", storage=storage, sampler=_generation_sampler(spec, g))
            trials = [study.ask() for _ in range(spec.population)]
            cands = [{**_suggest(t, spec.bounds), **spec.fixed} for t in trials]
            if evaluate is None:
                vals, status = run_batch(cands, spec.training)
                obj = objectives_of(vals, status, reference[:len(spec.training)])
            else:
                obj = np.asarray(evaluate(cands, spec.training), dtype=float).reshape(len(cands), -1)
            told = [(t.number, [float(v) for v in o] if np.all(np.isfinite(o)) else None)
                    for t, o in zip(trials, obj)]
            study.set_user_attr("progress", {"generations": g + 1, "tell": told})
            for n, v in told:
                if v is None:
                    study.tell(n, state=optuna.trial.TrialState.FAIL)
                else:
                    study.tell(n, v)
            best = obj[np.all(np.isfinite(obj), axis=1)]
            note = "" if best.size == 0 else ", best " + ", ".join(
                f"{n} {best[:, i].min():.3f}" for i, n in enumerate(spec.objectives))
            prog.emit(g + 1, note)
        front_trials = study.best_trials
        if not front_trials:
            raise ParameterError("tuning found no finite trial (every candidate diverged); narrow `params`")
        front_params = [{**{k: t.params[k] for k in spec.bounds}, **spec.fixed} for t in front_trials]
        train = np.array([t.values for t in front_trials])
        if evaluate is None:
            vals, status = run_batch(front_params, spec.test)
            test = objectives_of(vals, status, reference[len(spec.training):])
        else:
            test = np.asarray(evaluate(front_params, spec.test), dtype=float).reshape(len(front_params), -1)
    finally:
        if client is not None:
            client.close()
    w = np.array([spec.choose.get(o, 1.0) for o in spec.objectives])
    k = int(np.argmin(train @ w))
    names = list(spec.objectives)
    front = [{"params": p, "train": dict(zip(names, map(float, tr))), "test": dict(zip(names, map(float, te)))}
             for p, tr, te in zip(front_params, train, test)]
    chosen = front_params[k]
    cfile = write_controller_file(out / "chosen.toml", spec.controller, chosen,
                                  {"tool": "mrsuspension tune", "objectives": ",".join(names),
                                   "training_roads": "; ".join(c.label() for c in spec.training),
                                   "delay_s": spec.delay, "layout": spec.layout})
    elapsed = time.perf_counter() - t_start
    n_trials = len([t for t in study.get_trials(deepcopy=False)
                    if t.state == optuna.trial.TrialState.COMPLETE])
    res = TuneResult(success=True, status="complete",
                     message=f"{spec.generations} generations x {spec.population} candidates; Pareto front "
                             f"of {len(front)} points on the training roads, evaluated on "
                             f"{len(spec.test)} test roads; chosen point written to {cfile}",
                     chosen=chosen, chosen_train=front[k]["train"], chosen_test=front[k]["test"],
                     front=front, n_trials=n_trials, n_generations=spec.generations, n_resumed=n_resumed,
                     plant_steps=steps, elapsed_s=elapsed,
                     plant_steps_per_s=steps / elapsed if elapsed > 0 else 0.0,
                     controller_file=cfile, executor=executor)
    from .._jsonutil import dumps as dump_json
    _write_text((out / "pareto.json"), dump_json({**res.to_dict(), "objectives_unit":
                                                "metric / passive car's metric on the same road, "
                                                "mean over the roads"}, indent=1))
    return res


def _generation_sampler(spec: TuneSpec, generation: int):
    """The NSGA-II sampler that asks generation ``generation``'s candidates.

    Seeded from ``(spec.seed, generation)`` (:class:`numpy.random.SeedSequence`),
    so that the candidates of a generation do not depend on whether the run
    was interrupted before it: the sampler's other state (the population, its
    ranks) is read from the study's storage. Optuna's public API only.
    """
    import optuna
    seed = int(np.random.SeedSequence([int(spec.seed), int(generation)]).generate_state(1)[0])
    return optuna.samplers.NSGAIISampler(population_size=spec.population, seed=seed)


def evaluate_passive(spec: TuneSpec, engine: str, metrics: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """The passive car's metrics on the training then the test roads: (n_roads, n_metrics)."""
    from ..control import Passive
    from ..params import Actuator
    from ..simulate import Scenario, simulate
    roads = list(spec.training) + list(spec.test)
    scs = [Scenario(controller=Passive(), road=r.build(), passive_damping=spec.layout == "parallel",
                    actuator=Actuator(delay=spec.delay, max_delay=max(0.1, spec.delay + 0.01)))
           for r in roads]
    res = simulate(scs, t_end=spec.t_end, dt=spec.dt, control_dt=spec.control_dt, record=False, engine=engine)
    if not res.success:
        raise ParameterError("the passive car diverged on a tuning road; check the roads")
    return np.stack([np.asarray(res.summary[m]) for m in metrics], axis=-1), np.asarray(res.status)
