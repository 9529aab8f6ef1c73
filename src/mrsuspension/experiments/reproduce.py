"""``reproduce``: every simulated table and figure of the paper, as data.

:func:`run_all` runs the experiments and returns a :class:`Reproduction`
(plain data); :mod:`mrsuspension.report.render` writes it to disk. The
readings of the paper's ambiguous points are stated in ``readings``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from .control_benchmark import BenchmarkData, run_control_benchmark
from .bump import BUMP_KEYS, BumpData, run_bump, run_time_varying
from .damper_model import DamperModelData, run_damper_model
from .delay_sweep import PAPER_DELAYS, SweepData, degradation_delay, run_delay_sweep
from .paper_values import PAPER
from .random_road import RandomData, run_random
from .resume import StepStore
from .setup import ALL_CONTROLLERS, PAPER_CONTROLLERS, Setup, default_engine

__all__ = ["Reproduction", "run_all", "critical_delays", "READING_VARIANTS", "CRITICAL_STEP", "BENCHMARK_STEP"]

#: The alternative readings run beside the main one on the bump (docs/errata.md §2).
READING_VARIANTS = (("current", "parallel"), ("force", "parallel"), ("current", "replace"),
                    ("force", "replace"), ("ideal", "parallel"))


@dataclass
class Reproduction:
    """Everything ``reproduce`` computed (plain data, no plotting)."""

    setup: Setup
    quick: bool
    bump: BumpData
    bump_variants: dict
    time_varying: BumpData
    random: RandomData
    random_eq22: RandomData
    random_replace: RandomData
    sweep: SweepData
    sweep_eq22: SweepData
    sweep_fixed_design: SweepData
    sweep_ideal: SweepData
    critical: dict | None
    timings: dict = field(default_factory=dict)
    control_benchmark: BenchmarkData | None = None
    damper_model: DamperModelData | None = None

    def results_json(self) -> dict:
        """The ``results.json`` document (schema of the reproduction issue)."""
        bump = {c: {k: self.bump.metrics[c][k] for k in BUMP_KEYS} for c in self.bump.controllers}
        sweep = {"delays_s": list(self.sweep.delays)}
        for c, v in self.sweep.values.items():
            sweep[c] = {k: v[k] for k in ("body_acc_rms_m_s2", "deflection_rms_m", "tire_deflection_rms_m", "status")}
        rnd = {c: {k: self.random.metrics[c][k] for k in
                   ("body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N", "body_acc_weighted_rms_m_s2",
                    "first_peak_gain_per_s2")} | {"comfort_class": self.random.metrics[c]["comfort_class"],
                                           "status": self.random.metrics[c]["status"]}
               for c in self.random.controllers}
        variants = {f"{r}/{l}": {c: {k: d.metrics[c][k] for k in BUMP_KEYS} for c in d.controllers}
                    for (r, l), d in self.bump_variants.items()}
        doc = {
            "bump": bump,
            "delay_sweep": sweep,
            "random": rnd,
            "paper": PAPER,
            "control_benchmark": None if self.control_benchmark is None else self.control_benchmark.as_json(),
            "readings": {
                "damper_delay": self.setup.reading,
                "random_road": self.setup.random_road,
                "damper_layout": self.setup.layout,
                "f0": (f"f0 = {self.setup.damper.f0:g} N offset force (Table 3 'F0' read as f0), "
                       + ("absorbed in the static equilibrium as a preload" if self.setup.damper.offset == "preload"
                          else "acting as Eq. 1 prints it") + " (docs/errata.md §2)"),
                "design_delay": "equal to the plant delay (Tables 5-7); 28 ms on the bump and random road",
                "settling": "time after the bump start from which the response stays within +-5 % of its peak",
                "random_road_model": ("iso = ISO-scaled filtered white noise with G_q(n0) = 64e-6 m^3, "
                                      "v = 20 m/s; eq22 = Eq. 22 as printed"),
            },
            "extra": {
                "bump_reading_variants": variants,
                "time_varying_delay": {c: {k: self.time_varying.metrics[c][k] for k in BUMP_KEYS}
                                       for c in self.time_varying.controllers},
                "random_mr_replacing_cs": {c: {k: self.random_replace.metrics[c][k] for k in
                                               ("body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N",
                                                "body_acc_weighted_rms_m_s2", "first_peak_gain_per_s2")}
                                           for c in self.random_replace.controllers},
                "random_eq22": {c: {k: self.random_eq22.metrics[c][k] for k in
                                    ("body_acc_rms_m_s2", "deflection_rms_m", "tire_load_rms_N", "first_peak_gain_per_s2")}
                                for c in self.random_eq22.controllers},
                "delay_sweep_eq22": {"delays_s": list(self.sweep_eq22.delays)} | {
                    c: v for c, v in self.sweep_eq22.values.items()},
                "delay_sweep_fixed_design_delay": {"design_delay_s": self.sweep_fixed_design.design_delay,
                                                   "delays_s": list(self.sweep_fixed_design.delays)} | {
                    c: v for c, v in self.sweep_fixed_design.values.items()},
                "delay_sweep_ideal_actuator": {"delays_s": list(self.sweep_ideal.delays)} | {
                    c: v for c, v in self.sweep_ideal.values.items()},
                "degradation_delay_s": {c: degradation_delay(self.sweep, c) for c in self.sweep.values},
                "degradation_delay_ideal_actuator_s": {c: degradation_delay(self.sweep_ideal, c)
                                                     for c in self.sweep_ideal.values},
                "degradation_delay_note": "first swept delay [s] at which a_b RMS exceeds 1.5 x its 0 ms value "
                                          "or the run is not ok; null: no such delay within the swept delays",
                "critical_delay": self.critical,
                "damper_model": None if self.damper_model is None else {
                    "steps": self.damper_model.steps, "forces": self.damper_model.forces},
                "quick": self.quick,
                "timings_s": self.timings,
                "setup": self.setup.as_dict(),
            },
        }
        return doc


#: Label of the critical-delay step (LMI criteria, exact margins).
CRITICAL_STEP = "critical delay (LMI criteria, exact margins)"
#: Label of the control-benchmark step.
BENCHMARK_STEP = "control benchmark (every controller, 0/28/45 ms, both layouts, held-out seeds)"


def run_all(*, quick: bool = False, setup: Setup | None = None,
            progress: Callable[[str], None] | None = None, store: StepStore | None = None,
            before_kernel: Callable[[], None] | None = None,
            critical_step: Callable[[], tuple] | None = None,
            benchmark_margins: Callable[[], dict] | None = None) -> Reproduction:
    """Run the paper's simulation section.

    ``quick`` shortens records and thins the delay grid (for tests); the
    full run follows Section V: 28 ms on the bump and the random road, delays
    0-45 ms in 5 ms steps for Tables 5-7. ``store`` (a :class:`StepStore`)
    keeps every finished step and loads the steps an identical earlier run
    finished; ``timings_s`` are then the times of the original computations.
    The steps that need no compiled kernel (the LMI criteria and exact
    margins, the damper model) run first; ``before_kernel`` is called after
    them, before the first simulation (``reproduce`` waits there for the
    kernel a process of its own compiles meanwhile, and then loads it from
    the disk cache). ``critical_step`` (optional) returns ``(critical-delay
    table, seconds)`` instead of computing it here (``reproduce`` computes it in
    its background process, so that this one never loads the LMI solvers), and
    ``benchmark_margins`` the control benchmark's ``dd_smc_comfort`` margins
    (:func:`.control_benchmark.comfort_smc_margins`) for the same reason.
    """
    setup = setup or Setup(engine=default_engine())
    say = progress or (lambda msg: None)
    t_bump = 2.0 if quick else 3.0
    t_rand = 8.0 if quick else 30.0
    t_sweep = 4.0 if quick else 20.0
    delays = PAPER_DELAYS[::3] if quick else PAPER_DELAYS
    timings = {}

    store = store or StepStore(None, {})

    def step(label, fn, timed=False):
        say(f"{label} ...")
        out = store.run(label, fn, timed=timed)
        timings[label] = round(store.compute_s[label], 3)
        if label not in store.loaded:
            say(f"{label} done in {timings[label]:.1f} s")
        return out

    critical = (step(CRITICAL_STEP, critical_step, timed=True) if critical_step is not None
                else step(CRITICAL_STEP, critical_delays))
    damper = step("damper model: step response and force characteristics (Section IV, Eq. 1-2)",
                  lambda: run_damper_model(setup))
    if before_kernel is not None:
        before_kernel()
    bump = step("bump, every controller (Table 4, Figs. 6-8)",
                lambda: run_bump(setup, controllers=ALL_CONTROLLERS, t_end=t_bump))
    variants = {}
    for reading, layout in READING_VARIANTS:
        variants[(reading, layout)] = step(
            f"bump, reading {reading}/{layout}",
            lambda r=reading, l=layout: run_bump(_variant(setup, r, l), controllers=PAPER_CONTROLLERS,
                                                 t_end=t_bump))
    tv = step("bump, time-varying delay <= 30 ms (Figs. 9-10)",
              lambda: run_time_varying(setup, t_end=t_bump))
    rnd = step("random road, every controller (Figs. 11-13, 23, 25; Tables 8-10)",
               lambda: run_random(setup, controllers=ALL_CONTROLLERS, t_end=t_rand))
    rnd_replace = step("random road, every controller, MR damper replacing c_s",
                       lambda: run_random(setup.with_(layout="replace"), controllers=ALL_CONTROLLERS,
                                          t_end=t_rand))
    rnd22 = step("random road as printed in Eq. 22",
                 lambda: run_random(setup.with_(random_road="eq22"), controllers=PAPER_CONTROLLERS,
                                    t_end=t_rand))
    sweep = step("delay sweep (Tables 5-7, Figs. 14-16)",
                 lambda: run_delay_sweep(setup, delays=delays, t_end=t_sweep))
    sweep22 = step("delay sweep on Eq. 22 as printed",
                   lambda: run_delay_sweep(setup.with_(random_road="eq22"), delays=delays, t_end=t_sweep))
    fixed = step("delay sweep with the design delay fixed at 28 ms",
                 lambda: run_delay_sweep(setup, delays=delays, t_end=t_sweep, design_delay=0.028))
    ideal = step("delay sweep with an ideal force actuator (no damper limits)",
                 lambda: run_delay_sweep(setup.with_(ideal_actuator=True), delays=delays, t_end=t_sweep))
    bench = step(BENCHMARK_STEP,
                 lambda: run_control_benchmark(setup, seeds=(100, 101) if quick else tuple(range(100, 110)),
                                               training_seeds=(0,) if quick else tuple(range(5)),
                                               t_end=1.0 if quick else 20.0,
                                               metrics_start=0.2 if quick else 1.0, progress=say,
                                               margins=benchmark_margins))
    return Reproduction(setup, quick, bump, variants, tv, rnd, rnd22, rnd_replace, sweep, sweep22, fixed,
                        ideal, critical, timings, bench, damper)


def _variant(setup: Setup, reading: str, layout: str) -> Setup:
    """``reading`` "ideal" is the current reading with an ideal force actuator."""
    if reading == "ideal":
        return setup.with_(reading="current", layout=layout, ideal_actuator=True)
    return setup.with_(reading=reading, layout=layout)


def critical_delays() -> dict | None:
    """The report's critical-delay table (:func:`mrsuspension.design.critical_delay_table`),
    None where the LMI solvers are not installed."""
    try:
        from ..design import critical_delay_table
    except ImportError:
        return None
    return critical_delay_table()
