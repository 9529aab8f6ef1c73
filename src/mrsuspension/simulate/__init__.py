"""Batched fixed-step simulation: one engine, a scenario is a batch of one."""
from __future__ import annotations

from typing import Callable, Iterable, Sequence

from .engine import run
from .result import SUMMARY_KEYS, SimulationResult
from .scenario import Scenario

__all__ = ["Scenario", "simulate", "SimulationResult", "SUMMARY_KEYS", "ENGINES", "AUTO_NUMPY_STEPS",
           "AUTO_NUMPY_COMPILE_STEPS", "AUTO_NUMPY_WIDTH", "numpy_cost", "choose_engine", "batch_kinds",
           "kernel_available"]

ENGINES = ("numpy", "numba", "auto")

#: ``engine="auto"`` runs a batch on the numpy reference when no law needs a compiled
#: function (no predictor, no registered law, no preview) and its cost there,
#: :func:`numpy_cost` (plant steps weighted by the batch width), is at most this: such
#: a batch ends there about when the compiled kernel would have loaded. On the 2-core
#: machine (``python benchmarks/bench_auto_engine.py``, 2026-12-18) the numpy reference
#: took 0.68-0.81 ms per plant step for one scenario, 0.83-0.84 ms for 16 and 1.9-2.0
#: ms for 64, and the kernel's first call in a process 0.80-1.2 s (numba's import and
#: the disk-cache load): one scenario breaks even at about 1000-1500 plant steps.
AUTO_NUMPY_STEPS = 1000
#: ``engine="auto"`` runs a batch with a user-registered law on the numpy reference when
#: its :func:`numpy_cost` is at most this: the kernel variant of a new set of registered
#: laws compiles first (17-25 s on the 2-core machine, then it is in the disk cache), about
#: the numpy reference's time for this many steps.
AUTO_NUMPY_COMPILE_STEPS = 20_000
#: The batch width at which a numpy-reference step costs twice one scenario's (the
#: per-call overhead of numpy's small-array operations dominates below it).
AUTO_NUMPY_WIDTH = 30


def numpy_cost(n_scenarios: int, n_steps: float) -> float:
    """The numpy reference's cost of a batch in plant steps of one scenario:
    ``n_steps * (1 + n_scenarios / AUTO_NUMPY_WIDTH)`` (see :data:`AUTO_NUMPY_STEPS`)."""
    return float(n_steps) * (1.0 + n_scenarios / AUTO_NUMPY_WIDTH)


def choose_engine(kinds: Callable[[], Iterable[int]], *, python_law: bool, cost: float, kernel_module: str,
                  preview: bool = False, numpy_steps: float = AUTO_NUMPY_STEPS) -> str:
    """The one rule of ``engine="auto"``: the quarter car (:func:`simulate`), the
    sensed quarter car (:func:`mrsuspension.sensing.simulate_sensed`) and the half
    and full car (:func:`mrsuspension.vehicle.run_vehicles`) each call it with
    their batch's figures.

    Parameters
    ----------
    kinds : callable
        Returns the batch's law kinds (asked only where the rule needs them:
        packing a batch costs milliseconds).
    python_law : bool
        The batch has a plain-Python law (:class:`~mrsuspension.control.PythonLaw`),
        which only the numpy reference runs.
    cost : float
        The batch's numpy cost in plant steps of one scenario (:func:`numpy_cost`).
    kernel_module : str
        The compiled kernel's module: once this process has loaded it, the kernel
        costs nothing to start.
    preview : bool
        A scenario reads a preview window (the kernel's).
    numpy_steps : float
        The numpy cost up to which built-in row laws run on numpy
        (:data:`AUTO_NUMPY_STEPS`; the sensed loop's is its own).

    Returns
    -------
    str
        "numpy" for a plain-Python law or without numba; "numba" beyond
        :data:`AUTO_NUMPY_COMPILE_STEPS`, with a preview window or a predictor law
        (scenario by scenario on numpy); "numpy" for a user-registered law (its
        kernel variant may first have to compile); "numba" beyond ``numpy_steps``
        or where the kernel is loaded; "numpy" otherwise.
    """
    import importlib.util
    import sys

    from ..control import laws
    from ..control.registry import law_spec
    if python_law or importlib.util.find_spec("numba") is None:
        return "numpy"
    if cost > AUTO_NUMPY_COMPILE_STEPS or preview:
        return "numba"
    found = {int(k) for k in kinds()}
    if any(law_spec(k).scalar for k in found):
        return "numba"      # the predictor laws, mpc: scenario by scenario on numpy
    if not found <= set(laws.BUILTIN_KINDS):
        return "numpy"      # a registered law: its kernel variant may first have to compile
    if cost > numpy_steps or kernel_module in sys.modules:
        return "numba"
    return "numpy"


def batch_kinds(scenarios, t_end: float, dt: float, control_dt: float) -> Callable[[], list]:
    """The ``kinds`` argument of :func:`choose_engine` for a quarter-car batch."""
    from .scenario import make_grid, pack_batch
    return lambda: pack_batch(scenarios, make_grid(t_end, dt, control_dt, 1)).kind.tolist()


def _auto_engine(scenarios, t_end: float, dt: float, control_dt: float) -> str:
    """The engine ``engine="auto"`` picks for :func:`simulate` (:func:`choose_engine`)."""
    from ..control import PythonLaw
    scs = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    if not (isinstance(dt, (int, float)) and dt > 0):
        return "numpy"      # which refuses the step by name
    return choose_engine(batch_kinds(scs, t_end, dt, control_dt),
                         python_law=any(isinstance(sc.controller, PythonLaw) for sc in scs),
                         cost=numpy_cost(len(scs), t_end / dt), kernel_module=__name__ + ".kernel",
                         preview=any(sc.preview is not None for sc in scs))


def kernel_available() -> bool:
    """True when the compiled kernel (:mod:`.kernel`, numba) imports."""
    try:
        from . import kernel  # noqa: F401
    except ImportError:
        return False
    return True


def simulate(scenarios: Scenario | Sequence[Scenario], *, t_end: float = 3.0, dt: float = 1e-4,
             control_dt: float = 1e-3, record_every: int = 1, record: bool = True,
             metrics_start: float = 0.0, engine: str = "auto",
             progress: Callable[[float], None] | None = None) -> SimulationResult:
    """Simulate a batch of scenarios.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        One scenario is a batch of one.
    t_end : float
        Duration [s].
    dt : float
        Plant step of the RK4 integrator [s]; 0.1 ms by default.
    control_dt : float
        Controller sample time [s] (zero-order hold); a whole multiple of ``dt``.
    record_every : int
        Keep every ``record_every``-th plant step in the time series.
    record : bool
        False keeps only the running metrics (``result.summary``): the memory
        then does not grow with ``t_end``.
    metrics_start : float
        Time [s] from which the running metrics accumulate.
    engine : {"auto", "numpy", "numba"}
        The readable numpy reference or the compiled kernel; the same results
        to the bit. "auto" (the default; "numpy" before 2026-12-18, when a
        10 s record of one scenario took about 70 s there against 1 s on the
        kernel): the kernel, except for a batch of built-in row laws (no
        predictor, no registered law, no preview) whose :func:`numpy_cost` is
        at most :data:`AUTO_NUMPY_STEPS` (about 1000 plant steps of one
        scenario), which the numpy reference ends before the kernel has
        loaded, in a process that has not loaded the kernel yet. The result's
        ``engine`` says which ran.
    progress : callable, optional
        Called with the completed fraction after each chunk.

    Returns
    -------
    SimulationResult
    """
    from .._validate import finite, run_arguments
    from ..errors import ParameterError

    scenarios = run_arguments(scenarios, Scenario, record=record, record_every=record_every, progress=progress)
    t_end_s = finite("t_end", t_end, "s")
    start_s = finite("metrics_start", metrics_start, "s")
    if t_end_s > 0 and start_s >= t_end_s:
        raise ParameterError(f"`metrics_start` = {start_s:g} s is not before `t_end` = {t_end_s:g} s: "
                             "no sample would enter the metrics; lower it or raise `t_end`")
    if engine == "auto":
        engine = _auto_engine(scenarios, t_end_s, dt, control_dt)
    if engine == "numpy":
        return run(scenarios, t_end=t_end, dt=dt, control_dt=control_dt, record_every=record_every,
                   record=record, metrics_start=metrics_start, progress=progress)
    if engine == "numba":
        from .kernel import step_chunk_numba
        return run(scenarios, t_end=t_end, dt=dt, control_dt=control_dt, record_every=record_every,
                   record=record, metrics_start=metrics_start, stepper=step_chunk_numba,
                   engine_name="numba", progress=progress)
    raise ParameterError(f"`engine` must be one of {ENGINES} (got {engine!r})")
