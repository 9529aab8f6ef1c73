"""The control benchmark: every controller at 0, 28 and 45 ms, both layouts,
two ISO 8608 roads, held-out road seeds, against passive, the best
fixed-current MR damper and skyhook.

Protocol
--------
* Gains of the tuned laws were set on road seeds 0-4 (ISO B, 20 m/s, 28 ms,
  layout replace); the benchmark reports on seeds 100 and up, on a second
  road class and speed (ISO C at 15 m/s), at other delays and in the other
  layout. The best fixed current is chosen here on seeds 0-4 only.
* Each (road, layout, delay) is one batch of every controller x seed;
  metrics come from ``metrics_start`` on (the roads start at rest), RMS and
  the ISO 2631-1 Wk a_w from every plant step (the engines' running metrics:
  no series is kept, so memory does not grow with the batch's records).
* The bump (Eq. 21) gives the peak body acceleration.
* A passive damping sweep (c_s soft to hard) on ISO B at 20 m/s is the
  comfort / road-holding reference curve.
* The faulted row: ``pred_lqr`` with estimated states and the sensor faults of
  :data:`BENCHMARK_FAULTS`, beside the same law with estimated states and no
  faults. ``reproduce`` runs it in the batch of its sensing section
  (:func:`mrsuspension.sensing.report.sensing_comparison` with ``faults``),
  whose unfaulted estimated run is the reference.

Simulation idealisation: every law reads the simulator's true state and road
height (the predictor laws use the road only through its filtered velocity).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np

from ..control import make_controller
from ..params import Actuator, SigmoidDamper, TravelStops, Vehicle
from ..roads import Bump, FilteredNoiseRoad
from ..sensing.faults import FaultEvent, FaultSchedule
from ..simulate import Scenario, simulate
from .setup import Setup
from ..errors import ParameterError

__all__ = ["BenchmarkData", "run_control_benchmark", "BENCHMARK_CONTROLLERS", "DELAY_AWARE",
           "ROADHOLDING_PRED_LQR", "run_robustness", "run_plant_fidelity", "ROBUSTNESS_CASES",
           "ROBUSTNESS_CONTROLLERS", "BENCHMARK_STOPS", "BENCHMARK_FAULTS", "FAULT_TARGET"]

#: Controllers of the benchmark (``passive_mr`` at its best fixed current).
BENCHMARK_CONTROLLERS = ("passive", "passive_mr", "skyhook", "clipped_lqr", "sh_add", "dd_smc",
                         "dd_smc_comfort", "pred_skyhook", "pred_sh_add", "pred_lqr", "pred_lqr_rh")
#: The laws that know the delay (the paper's Controller I and ours).
DELAY_AWARE = ("dd_smc", "dd_smc_comfort", "pred_skyhook", "pred_sh_add", "pred_lqr", "pred_lqr_rh")
#: ``pred_lqr`` weighted for road holding (ours, set on seeds 0-4 so that tyre-load RMS
#: <= 1.2x and deflection RMS <= 1.1x passive; examples/pred_lqr_roadholding.toml).
ROADHOLDING_PRED_LQR = dict(q_deflection=3.0e3, q_tire=3.0e4, r=2.4e-7, road_velocity_tau=0.01)
#: Currents [A] searched for the best fixed-current damper (on the training seeds).
FIXED_CURRENTS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.2)
#: Passive damping sweep [N s/m] (Table 3: 1317).
PASSIVE_SWEEP = (300.0, 500.0, 800.0, 1317.0, 2000.0, 3000.0, 4500.0)
ROADS = (("B", 20.0), ("C", 15.0))
DELAYS = (0.0, 0.028, 0.045)
LAYOUTS = ("replace", "parallel")
METRICS = ("body_acc_rms_m_s2", "body_acc_weighted_rms_m_s2", "deflection_rms_m", "tire_load_rms_N")
#: Travel stops of the plant-fidelity runs: examples/stops.toml (compression stop fitted to
#: the DYNA4 database's XC90 front jounce bumper; the rebound free travel is our assumption).
BENCHMARK_STOPS = TravelStops(free_travel_compression=0.0243, free_travel_rebound=0.08, stiffness=0.0,
                              progression=1.94e8)
#: Sensor faults of the faulted row: one 10-sample NaN burst (10 ms at the 1 kHz controller
#: sample) per second on the body accelerometer, from 0.5 s (ours).
BENCHMARK_FAULTS = FaultSchedule((FaultEvent("nan", "body_acc", start=0.5, duration=0.010, period=1.0),))
#: The faulted row's goal: a_b RMS within this fraction of the unfaulted run (ours).
FAULT_TARGET = 0.05
#: Where the robustness and plant-fidelity runs are made: ISO C at 15 m/s, 28 ms, MR damper replacing c_s.
FIDELITY_ROAD = ("C", 15.0)
DESIGN_DELAY = 0.028
ROBUSTNESS_CONTROLLERS = ("passive", "skyhook", "pred_lqr")
#: (case, sprung-mass factor, damper-force factor, plant delay [s]); the laws keep the
#: nominal model (Table 3 car, the setup's damper) and the 28 ms design delay.
ROBUSTNESS_CASES = (("nominal", 1.0, 1.0, 0.028), ("sprung mass x0.8", 0.8, 1.0, 0.028),
                    ("sprung mass x1.2", 1.2, 1.0, 0.028), ("damper force x0.8", 1.0, 0.8, 0.028),
                    ("damper force x1.2", 1.0, 1.2, 0.028), ("plant delay 20 ms", 1.0, 1.0, 0.020),
                    ("plant delay 35 ms", 1.0, 1.0, 0.035), ("plant delay 45 ms", 1.0, 1.0, 0.045))


@dataclass
class BenchmarkData:
    """Plain data of the benchmark.

    ``rows``: one dict per (controller, layout, road, delay) with mean and
    std over the seeds of each of :data:`METRICS`, ``n_ok`` seeds that
    completed; ``bump``: peak body acceleration per (controller, layout,
    delay); ``fixed_current_A``: the best fixed current per layout (chosen on
    the training seeds); ``passive_sweep``: (c_s, a_b RMS, tyre-load RMS).
    """

    seeds: tuple
    training_seeds: tuple
    t_end: float
    metrics_start: float
    rows: list
    bump: list
    fixed_current_A: dict
    passive_sweep: list
    controllers: tuple = BENCHMARK_CONTROLLERS
    comfort_smc_margins: dict | None = None
    timings: dict = field(default_factory=dict)
    robustness: list = field(default_factory=list)
    plant_fidelity: list = field(default_factory=list)

    def row(self, controller: str, layout: str, road: str, delay: float) -> dict:
        for r in self.rows:
            if (r["controller"], r["layout"], r["road"]) == (controller, layout, road) \
                    and abs(r["delay_s"] - delay) < 1e-12:
                return r
        raise KeyError((controller, layout, road, delay))

    def bump_peak(self, controller: str, layout: str, delay: float) -> float:
        for r in self.bump:
            if (r["controller"], r["layout"]) == (controller, layout) and abs(r["delay_s"] - delay) < 1e-12:
                return r["body_acc_peak_m_s2"]
        raise KeyError((controller, layout, delay))

    def delay_cost(self, controller: str, layout: str, road: str, delay: float = 0.028) -> float:
        """a_b RMS at ``delay`` over a_b RMS at 0 ms, minus 1 (same law)."""
        a = self.row(controller, layout, road, delay)["body_acc_rms_m_s2"]["mean"]
        b = self.row(controller, layout, road, 0.0)["body_acc_rms_m_s2"]["mean"]
        return a / b - 1.0

    def targets(self) -> dict:
        """The benchmark's targets (layout replace, 28 ms, ISO B 20 m/s) with
        the measured values, the best delay-aware law chosen by a_b RMS."""
        road = "iso-B@20"
        mean = lambda c, d=0.028, lay="replace", m="body_acc_rms_m_s2": self.row(c, lay, road, d)[m]["mean"]  # noqa: E731
        best = min((c for c in DELAY_AWARE if c != "pred_lqr_rh"), key=lambda c: mean(c))
        passive, sky = mean("passive"), mean("skyhook")
        rh = "pred_lqr_rh"
        never_worse = all(mean(best, d) <= mean("skyhook", d) for d in DELAYS)
        out = {
            "best_delay_aware_law": best,
            "body_acc_rms_over_passive": mean(best) / passive,
            "body_acc_rms_over_skyhook": mean(best) / sky,
            "tire_load_rms_over_skyhook": mean(best, m="tire_load_rms_N") / mean("skyhook", m="tire_load_rms_N"),
            "tire_load_rms_over_passive": mean(best, m="tire_load_rms_N") / mean("passive", m="tire_load_rms_N"),
            "bump_peak_over_passive": self.bump_peak(best, "replace", 0.028) / self.bump_peak("passive", "replace", 0.028),
            "delay_cost_28ms": self.delay_cost(best, "replace", road),
            "roadholding_variant": rh,
            "roadholding_tire_load_rms_over_passive": mean(rh, m="tire_load_rms_N") / mean("passive", m="tire_load_rms_N"),
            "roadholding_deflection_rms_over_passive": mean(rh, m="deflection_rms_m") / mean("passive", m="deflection_rms_m"),
            "roadholding_body_acc_rms_over_passive": mean(rh) / passive,
            "best_never_worse_than_skyhook_0_45ms": bool(never_worse),
        }
        goals = {"body_acc_rms_over_passive": ("<=", 0.80), "body_acc_rms_over_skyhook": ("<=", 0.85),
                 "tire_load_rms_over_skyhook": ("<=", 1.0), "bump_peak_over_passive": ("<=", 0.65),
                 "delay_cost_28ms": ("<=", 0.10), "roadholding_tire_load_rms_over_passive": ("<=", 1.2),
                 "roadholding_deflection_rms_over_passive": ("<=", 1.1),
                 "roadholding_body_acc_rms_over_passive": ("<=", 0.90)}
        out["met"] = {k: bool(out[k] <= v) for k, (_, v) in goals.items()}  # tyre load / passive: reported, no goal
        out["met"]["best_never_worse_than_skyhook_0_45ms"] = bool(never_worse)
        out["goals"] = {"unit": "as the measured value"} | {k: v for k, (_, v) in goals.items()}
        out["unit"] = "ratios of like quantities; delay_cost_28ms = a_b RMS at 28 ms / at 0 ms - 1"
        return out

    def as_json(self) -> dict:
        return {"seeds": list(self.seeds), "training_seeds": list(self.training_seeds),
                "t_end_s": self.t_end, "metrics_start_s": self.metrics_start,
                "fixed_current_A": self.fixed_current_A, "rows": self.rows, "bump": self.bump,
                "passive_sweep": self.passive_sweep, "targets": self.targets(),
                "dd_smc_comfort_margins": self.comfort_smc_margins,
                "tire_load_rms_over_passive_and_skyhook": self.tire_load_costs(),
                "deflection_rms_over_passive_and_skyhook": self.travel_costs(),
                "robustness": self.robustness, "plant_fidelity": self.plant_fidelity,
                "delay_cost_28ms": {"unit": "fraction: a_b RMS at 28 ms / at 0 ms - 1"} | {
                    f"{lay}/{road}": {"unit": "fraction"} | {c: self.delay_cost(c, lay, road) for c in self.controllers}
                    for lay in LAYOUTS for road in sorted({r["road"] for r in self.rows})}}


    def tire_load_costs(self, layout: str = "replace", delay: float = 0.028) -> dict:
        """Tyre-load RMS of every law over passive's and over skyhook's, per road."""
        return self.costs("tire_load_rms_N", "tyre-load RMS", layout, delay)

    def travel_costs(self, layout: str = "replace", delay: float = 0.028) -> dict:
        """Suspension-deflection (travel) RMS of every law over passive's and over skyhook's, per road."""
        return self.costs("deflection_rms_m", "suspension-deflection (travel) RMS", layout, delay)

    def costs(self, metric: str, label: str, layout: str = "replace", delay: float = 0.028) -> dict:
        """``metric``'s mean (``label`` in the unit's words) of every law over passive's and
        over skyhook's, per road (``over_passive``, ``over_skyhook``; None where a mean is missing)."""
        out = {"unit": f"ratio of {label}", "layout": layout, "delay_s": delay}
        for road in sorted({r["road"] for r in self.rows}):
            ref = {c: self.row(c, layout, road, delay)[metric]["mean"] for c in ("passive", "skyhook")
                   if c in self.controllers}
            out[road] = {}
            for c in self.controllers:
                v = self.row(c, layout, road, delay)[metric]["mean"]
                out[road][c] = {f"over_{k}": (v / r if v is not None and r else None) for k, r in ref.items()}
        return out


def comfort_smc_margins(design_delay: float = 0.028) -> dict:
    """Delay margins of ``dd_smc_comfort``'s linearised loop (ideal force
    actuator, inside the boundary layer): the exact margin with the design
    delay following the plant delay and with it fixed at ``design_delay``
    (Chen-Gu-Nett, :mod:`mrsuspension.design.exact`), and the delay the
    Wirtinger LMI certifies (:mod:`mrsuspension.design.criteria`)."""
    from ..design.criteria import max_certified_delay
    from ..design.loops import loop_of, margin_of
    c = make_controller("dd_smc_comfort", design_delay=design_delay)
    matched = margin_of(c, matched=True)
    fixed = margin_of(c, matched=False)
    A0, A1 = loop_of(c, 0.0).matched()
    cert = max_certified_delay(A0, A1, criterion="wirtinger")
    return {"design_delay_s": design_delay, "exact_margin_matched_s": matched.margin,
            "exact_margin_fixed_design_s": fixed.margin,
            "wirtinger_certified_delay_s": cert.delay if cert.success else None,
            "status": matched.status}


def _build(name: str, delay: float, fixed_current: float, params: dict | None = None):
    """A benchmark controller; ``params`` (``reproduce --param``) replace its defaults."""
    kw = dict(params or {})
    if name == "passive_mr":
        kw.setdefault("current", fixed_current)
    if name == "pred_lqr_rh":
        return make_controller("pred_lqr", **(ROADHOLDING_PRED_LQR | kw))
    if name in ("dd_smc", "dd_smc_comfort"):
        kw.setdefault("design_delay", delay)
    return make_controller(name, **kw)


def _road(cls: str, speed: float, seed: int):
    return FilteredNoiseRoad(road_class=cls, speed=speed, seed=seed)


def _best_fixed_current(setup: Setup, layout: str, seeds, t_end: float, metrics_start: float) -> float:
    scs = [Scenario(controller=make_controller("passive_mr", current=c), road=_road("B", 20.0, s),
                    damper=setup.damper, passive_damping=layout == "parallel")
           for c in FIXED_CURRENTS for s in seeds]
    res = simulate(scs, t_end=t_end, dt=setup.dt, control_dt=setup.control_dt, engine=setup.engine,
                   record=False, metrics_start=metrics_start)
    a = res.summary["body_acc_rms"].reshape(len(FIXED_CURRENTS), len(seeds)).mean(axis=1)
    return float(FIXED_CURRENTS[int(np.argmin(a))])


def _scaled_damper(damper: SigmoidDamper, k: float) -> SigmoidDamper:
    """The damper whose force (Eq. 1-2) is ``k`` times ``damper``'s at every state and current."""
    return replace(damper, f0=k * damper.f0, b1=k * damper.b1, b2=k * damper.b2, c1=k * damper.c1,
                   c2=k * damper.c2)


class _Batch:
    """Scenarios of several tables run as one :func:`simulate` call, read back part by part.

    One call instead of one per table: the lane groups of every table share the
    kernel's threads (a table of 30 scenarios is four lane groups, too few to keep
    two threads busy to its end), and the per-call set-up is paid once. The batch
    is ordered by law and predictor horizon, so that the predictor laws fill lane
    groups of one horizon (a group of them predicts on lanes; a mixed group
    predicts lane by lane) and run first, and read back in the parts' order
    (the benchmark's 1850 records of 20 s: 29-35 s against 45 s in twenty
    calls; benchmarks/README.md, Measurement log). Every scenario is computed on its own lanes, so each
    part's numbers are the ones its own call gives
    (``tests/test_control_benchmark.py``)."""

    def __init__(self):
        self.scenarios: list = []
        self.parts: dict = {}

    def add(self, key, scenarios) -> None:
        start = len(self.scenarios)
        self.scenarios.extend(scenarios)
        self.parts[key] = slice(start, len(self.scenarios))

    def run(self, setup: Setup, **kw) -> dict:
        """Simulate every part's scenarios in one batch; returns part key -> its result
        (``summary``, ``running``, ``status`` of its scenarios, in order)."""
        order = sorted(range(len(self.scenarios)), key=lambda i: _lane_key(self.scenarios[i]))
        res = simulate([self.scenarios[i] for i in order], dt=setup.dt, control_dt=setup.control_dt,
                       engine=setup.engine, record=False, **kw)
        back = np.empty(len(order), dtype=np.int64)
        back[order] = np.arange(len(order))
        status = np.array(res.status, dtype=object)[back]
        return {key: SimpleNamespace(summary={k: v[back[sl]] for k, v in res.summary.items()},
                                     running={k: v[back[sl]] for k, v in res.running.items()},
                                     status=tuple(status[sl]))
                for key, sl in self.parts.items()}


def _lane_key(sc: Scenario) -> tuple:
    """Where a scenario goes in a :class:`_Batch`: the predictor laws first, longest
    horizon (the law's own, else the actuator's delay) first, as they cost the most
    per step; then the other laws by name."""
    predictive = hasattr(sc.controller, "horizon_samples")    # the laws of control.predictive
    horizon = getattr(sc.controller, "horizon", None)
    horizon = sc.actuator.delay if horizon is None else horizon
    return (not predictive, -horizon if predictive else 0.0, type(sc.controller).__name__)


def _metric_rows(res, names, n, extra) -> list:
    ok = np.array([s == "ok" for s in res.status])
    values = {"body_acc_rms_m_s2": res.summary["body_acc_rms"], "deflection_rms_m": res.summary["deflection_rms"],
              "tire_load_rms_N": res.summary["tire_load_rms"]}
    rows = []
    for k, c in enumerate(names):
        sl = slice(k * n, (k + 1) * n)
        row = dict(extra, controller=c, n_ok=int(ok[sl].sum()), n_seeds=n)
        for m, v in values.items():
            row[m] = _stats(v[sl], ok[sl])
        rows.append((row, sl, ok))
    return rows


def _robustness_batch(setup: Setup, batch: _Batch, seeds, controllers, cases) -> None:
    """Add the robustness cases' scenarios to ``batch`` (part ``("robustness", case)``)."""
    cls, speed = FIDELITY_ROAD
    nominal = Vehicle()
    for case, mass, force, delay in cases:
        act = Actuator(delay=delay, reading=setup.reading, max_delay=max(0.1, delay + 0.01))
        plant = nominal.with_(sprung_mass=mass * nominal.sprung_mass)
        damper = _scaled_damper(setup.damper, force)
        batch.add(("robustness", case),
                  [Scenario(controller=(make_controller(c, horizon=DESIGN_DELAY) if c.startswith("pred_")
                                        else make_controller(c)),
                            road=_road(cls, speed, s), actuator=act, damper=damper, vehicle=plant,
                            passive_damping=False, model_vehicle=nominal, model_damper=setup.damper)
                   for c in controllers for s in seeds])


def _robustness_rows(parts: dict, seeds, controllers, cases) -> list:
    cls, speed = FIDELITY_ROAD
    rows = []
    for case, mass, force, delay in cases:
        for row, _, _ in _metric_rows(parts[("robustness", case)], controllers, len(seeds),
                                      {"case": case, "sprung_mass_ratio": mass, "damper_force_ratio": force,
                                       "plant_delay_s": delay, "design_delay_s": DESIGN_DELAY,
                                       "road": f"iso-{cls}@{speed:g}", "layout": "replace"}):
            rows.append(row)
    for r in rows:
        ref = next(q for q in rows if q["case"] == cases[0][0] and q["controller"] == r["controller"])
        a, b = r["body_acc_rms_m_s2"]["mean"], ref["body_acc_rms_m_s2"]["mean"]
        r["body_acc_rms_over_nominal"] = a / b if a is not None and b else None
    return rows


def run_robustness(setup: Setup = Setup(), *, seeds=tuple(range(100, 110)), t_end: float = 20.0,
                   metrics_start: float = 1.0, controllers=ROBUSTNESS_CONTROLLERS, cases=ROBUSTNESS_CASES) -> list:
    """Model mismatch on held-out seeds (ISO C at 15 m/s, MR damper replacing c_s).

    The plant's sprung mass, damper force or delay departs from the model
    the laws are designed and predict with (Table 3 car, the setup's damper,
    28 ms: ``Scenario.model_vehicle`` / ``model_damper`` and the predictor's
    horizon). One row per (case, controller): metrics mean/std over the seeds
    and ``body_acc_rms_over_nominal`` (same law, nominal plant)."""
    batch = _Batch()
    _robustness_batch(setup, batch, seeds, controllers, cases)
    parts = batch.run(setup, t_end=t_end, metrics_start=metrics_start)
    return _robustness_rows(parts, seeds, controllers, cases)


_TYRES = ("linear", "unilateral")


def _fidelity_batch(setup: Setup, batch: _Batch, seeds, controllers, fixed_current: float,
                    stops: TravelStops | None) -> None:
    """Add the plant-fidelity scenarios to ``batch`` (part ``("fidelity", tyre)``)."""
    cls, speed = FIDELITY_ROAD
    act = Actuator(delay=DESIGN_DELAY, reading=setup.reading, max_delay=0.1)
    for tyre in _TYRES:
        veh = Vehicle(tire_contact=tyre, stops=stops)
        batch.add(("fidelity", tyre),
                  [Scenario(controller=_build(c, DESIGN_DELAY, fixed_current, setup.controller_params.get(c)),
                            road=_road(cls, speed, s), actuator=act, damper=setup.damper, vehicle=veh,
                            passive_damping=False)
                   for c in controllers for s in seeds])


def _fidelity_rows(parts: dict, seeds, controllers, span: float, stops: TravelStops | None) -> list:
    cls, speed = FIDELITY_ROAD
    rows = []
    for tyre in _TYRES:
        res = parts[("fidelity", tyre)]
        rn = res.running
        for row, sl, ok in _metric_rows(res, controllers, len(seeds),
                                        {"tyre": tyre, "stops": None if stops is None else stops.to_dict(),
                                         "road": f"iso-{cls}@{speed:g}", "layout": "replace",
                                         "delay_s": DESIGN_DELAY}):
            row["lift_off_time_fraction"] = _stats(rn["lift_off_time_s"][sl] / span, ok[sl])
            row["lift_off_count"] = _stats(rn["lift_off_count"][sl], ok[sl]) | {"unit": "flights per record"}
            row["longest_flight_s"] = _stats(rn["longest_flight_s"][sl], ok[sl])
            row["tire_force_min_N"] = _stats(rn["tire_force_min_N"][sl], ok[sl])
            row["stop_contact_time_fraction"] = _stats(rn["stop_contact_time_s"][sl] / span, ok[sl])
            row["stop_force_peak_N"] = _stats(rn["stop_force_peak_N"][sl], ok[sl])
            rows.append(row)
    return rows


def run_plant_fidelity(setup: Setup = Setup(), *, seeds=tuple(range(100, 110)), t_end: float = 20.0,
                       metrics_start: float = 1.0, controllers=BENCHMARK_CONTROLLERS,
                       fixed_current: float = 0.0, stops: TravelStops | None = BENCHMARK_STOPS) -> list:
    """Every law under both tyre readings, with travel stops (ISO C at 15 m/s, 28 ms,
    MR damper replacing c_s, held-out seeds): metrics plus the wheel's time off the
    road and the time on the stops, as fractions of the measured time."""
    batch = _Batch()
    _fidelity_batch(setup, batch, seeds, controllers, fixed_current, stops)
    parts = batch.run(setup, t_end=t_end, metrics_start=metrics_start)
    return _fidelity_rows(parts, seeds, controllers, t_end - metrics_start, stops)


def _stats(values: np.ndarray, ok: np.ndarray) -> dict:
    v = values[ok]
    if v.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None}
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "min": float(v.min()), "max": float(v.max())}


def run_control_benchmark(setup: Setup = Setup(), *, seeds=tuple(range(100, 110)),
                          training_seeds=tuple(range(5)), t_end: float = 20.0,
                          metrics_start: float = 1.0, controllers=BENCHMARK_CONTROLLERS,
                          progress=None, robustness: bool = True, plant_fidelity: bool = True,
                          margins=None) -> BenchmarkData:
    """Run the benchmark (see the module docstring).

    Every random-road record of the benchmark (the tables of both layouts, every
    delay and road, the passive sweep, the robustness and plant-fidelity runs) is
    one batch on the engine, after the fixed-current search whose result it
    needs; the bumps are a second.

    Parameters
    ----------
    setup : Setup
        Engine, step sizes, damper and delay reading; ``setup.layout`` is ignored
        (both layouts run).
    seeds, training_seeds : sequences of int
        Held-out seeds reported, seeds the fixed current is chosen on.
    t_end, metrics_start : float
        Record length and start of the metrics [s].
    robustness, plant_fidelity : bool
        Also run :func:`run_robustness` (the laws of :data:`ROBUSTNESS_CONTROLLERS`
        that are benchmarked) and :func:`run_plant_fidelity`.
    progress : callable, optional
        Called with a one-line message as the benchmark goes (the batch's share done).
    margins : callable, optional
        Returns :func:`comfort_smc_margins`' result (``reproduce`` computes it in
        its background process); default: computed here.
    """
    seeds, training_seeds = tuple(int(s) for s in seeds), tuple(int(s) for s in training_seeds)
    if set(seeds) & set(training_seeds):
        raise ParameterError("`seeds` must not overlap `training_seeds` (held-out evaluation)")
    say = progress or (lambda msg: None)
    fixed = {lay: _best_fixed_current(setup, lay, training_seeds, t_end, metrics_start) for lay in LAYOUTS}
    names = tuple(controllers)
    n = len(seeds)
    batch, bumps = _Batch(), _Batch()
    for lay in LAYOUTS:
        for delay in DELAYS:
            act = Actuator(delay=delay, reading=setup.reading, max_delay=max(0.1, delay + 0.01))
            for cls, speed in ROADS:
                batch.add((lay, delay, cls, speed),
                          [Scenario(controller=_build(c, delay, fixed[lay], setup.controller_params.get(c)),
                                    road=_road(cls, speed, s), actuator=act, damper=setup.damper,
                                    passive_damping=lay == "parallel")
                           for c in names for s in seeds])
            bumps.add((lay, delay), [Scenario(controller=_build(c, delay, fixed[lay], setup.controller_params.get(c)),
                                              road=Bump(), actuator=act, damper=setup.damper,
                                              passive_damping=lay == "parallel") for c in names])
    batch.add("sweep", [Scenario(controller=make_controller("passive"), road=_road("B", 20.0, s),
                                 vehicle=Vehicle(passive_damping=c)) for c in PASSIVE_SWEEP for s in seeds])
    robust_names = tuple(c for c in ROBUSTNESS_CONTROLLERS if c in names)
    robustness = robustness and bool(robust_names)
    if robustness:
        _robustness_batch(setup, batch, seeds, robust_names, ROBUSTNESS_CASES)
    if plant_fidelity:
        _fidelity_batch(setup, batch, seeds, names, fixed["replace"], BENCHMARK_STOPS)
    say(f"control benchmark: {len(batch.scenarios)} records of {t_end:g} s in one batch (both layouts, "
        f"{len(DELAYS)} delays, {len(ROADS)} roads, the passive sweep"
        + (", robustness" if robustness else "") + (", plant fidelity" if plant_fidelity else "") + ")")
    shown = [0]

    def tick(frac: float) -> None:
        quarters = int(4 * frac + 1e-3)
        if quarters > shown[0]:
            shown[0] = quarters
            say(f"control benchmark: {25 * quarters} % of the batch")

    parts = batch.run(setup, t_end=t_end, metrics_start=metrics_start, progress=tick)
    rows = []
    for lay in LAYOUTS:
        for delay in DELAYS:
            for cls, speed in ROADS:
                res = parts[(lay, delay, cls, speed)]
                ok = np.array([s == "ok" for s in res.status])
                values = {"body_acc_rms_m_s2": res.summary["body_acc_rms"],
                          "body_acc_weighted_rms_m_s2": res.running["body_acc_weighted_rms"],
                          "deflection_rms_m": res.summary["deflection_rms"],
                          "tire_load_rms_N": res.summary["tire_load_rms"]}
                for k, c in enumerate(names):
                    sl = slice(k * n, (k + 1) * n)
                    row = {"controller": c, "layout": lay, "road": f"iso-{cls}@{speed:g}",
                           "road_class": cls, "speed_m_s": speed, "delay_s": delay,
                           "n_ok": int(ok[sl].sum()), "n_seeds": n}
                    for m in METRICS:
                        row[m] = _stats(values[m][sl], ok[sl])
                    rows.append(row)
    bparts = bumps.run(setup, t_end=3.0)
    bump = [{"controller": c, "layout": lay, "delay_s": delay,
             "body_acc_peak_m_s2": float(bparts[(lay, delay)].summary["body_acc_peak"][k]),
             "deflection_peak_m": float(bparts[(lay, delay)].summary["deflection_peak"][k])}
            for lay in LAYOUTS for delay in DELAYS for k, c in enumerate(names)]
    sres = parts["sweep"]
    sweep = [{"damping_N_s_m": c,
              "body_acc_rms_m_s2": float(sres.summary["body_acc_rms"][k * n:(k + 1) * n].mean()),
              "tire_load_rms_N": float(sres.summary["tire_load_rms"][k * n:(k + 1) * n].mean()),
              "deflection_rms_m": float(sres.summary["deflection_rms"][k * n:(k + 1) * n].mean())}
             for k, c in enumerate(PASSIVE_SWEEP)]
    margins = ((margins or comfort_smc_margins)() if "dd_smc_comfort" in names else None)
    robust = _robustness_rows(parts, seeds, robust_names, ROBUSTNESS_CASES) if robustness else []
    fidelity = (_fidelity_rows(parts, seeds, names, t_end - metrics_start, BENCHMARK_STOPS)
                if plant_fidelity else [])
    return BenchmarkData(seeds=seeds, training_seeds=training_seeds, t_end=t_end,
                         metrics_start=metrics_start, rows=rows, bump=bump, fixed_current_A=fixed,
                         passive_sweep=sweep, controllers=names, comfort_smc_margins=margins,
                         robustness=robust, plant_fidelity=fidelity)
