"""A rig run against simulation (Section VI, Tables 8-10, Figs. 23 and 25).

A measured run gives the road (shaker-table displacement) and the responses:
body acceleration, suspension deflection, and the tyre load -- or the wheel
displacement, from which the tyre dynamic load k_t (z_t - z_r) follows. The
same road is replayed in simulation (:class:`~mrsuspension.roads.SampledRoad`,
:func:`~mrsuspension.simulate.simulate`) with the chosen controller, and the
Tables 8-10 metrics are computed for both:

* RMS sprung-mass (body) acceleration [m/s^2] (Table 8),
* RMS suspension dynamic deflection [cm] (Table 9),
* RMS tyre dynamic load [kN] (Table 10),

plus the Welch PSDs of body acceleration and tyre dynamic load (Figs. 23, 25).

Conventions (stated because a rig's offsets are unknown):

* the road is replayed relative to its first sample, z_r(t) - z_r(t0), from
  t = 0, and the simulated car starts at rest;
* all RMS values are taken about the record's mean (a static tyre load or a
  deflection offset in the rig signals does not count) and from ``start``
  seconds on (default 1 s), after the simulation's start-up transient;
* the simulation's outputs are sampled at the rig's times.
"""
from __future__ import annotations

from .._files import save_figure_atomic as _save_figure_atomic

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._jsonutil import clean
from ..errors import ParameterError
from .._validate import finite_array, nonnegative, positive
from ..params import Actuator, SigmoidDamper, Vehicle

__all__ = ["MetricRow", "RunComparison", "compare_run", "comparison_table", "plot_psd",
           "METRICS", "rig_example"]

#: (key, label, unit, scale from SI, table number) -- the paper's Tables 8-10.
METRICS = (
    ("body_acceleration", "Sprung mass acceleration (RMS)", "m/s^2", 1.0, 8),
    ("suspension_deflection", "Suspension dynamic deflection (RMS)", "cm", 100.0, 9),
    ("tire_load", "Tire dynamic load (RMS)", "kN", 1e-3, 10),
)


@dataclass(frozen=True)
class MetricRow:
    """One metric, test against simulation, in the paper's units."""

    key: str
    label: str
    unit: str
    table: int
    test: float
    simulation: float

    @property
    def difference(self) -> float:
        """(simulation - test) / test."""
        return (self.simulation - self.test) / self.test if self.test else float("nan")

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("key", "label", "unit", "table", "test", "simulation")}
        d["relative_difference"] = self.difference
        return clean(d)


@dataclass(frozen=True)
class RunComparison:
    """A rig run and its simulated replay.

    Attributes
    ----------
    controller : str
    metrics : tuple of MetricRow
        Tables 8-10 rows.
    time : ndarray (n,)
        Rig sample times from the start of the record [s].
    test, simulation : dict of str to ndarray
        body_acceleration [m/s^2], suspension_deflection [m], tire_load [N]
        (dynamic, about the mean), road [m].
    psd : dict of str to (f, test_pxx, sim_pxx)
        Welch PSDs of body acceleration and tyre dynamic load (Figs. 23, 25).
    start : float
        Metrics from this time on [s].
    source : str
    success, status, message
        ``status`` is the simulator's ("ok" or "diverged").
    """

    controller: str
    metrics: tuple
    time: np.ndarray = field(repr=False)
    test: dict = field(repr=False)
    simulation: dict = field(repr=False)
    psd: dict = field(repr=False)
    start: float
    source: str
    success: bool
    status: str
    message: str

    def to_dict(self) -> dict:
        return {"controller": self.controller, "source": self.source, "start_s": self.start,
                "metrics": [m.to_dict() for m in self.metrics], "success": self.success,
                "status": self.status, "message": self.message}


def compare_run(time, road, body_acceleration, suspension_deflection, tire_load=None,
                wheel_displacement=None, *, controller: str = "dd_smc",
                controller_params: dict | None = None, vehicle: Vehicle | None = None,
                damper: SigmoidDamper | None = None, actuator: Actuator | None = None,
                passive_damping: bool = True, start: float = 1.0, dt: float = 1e-4,
                control_dt: float = 1e-3, engine: str = "numba",
                psd_resolution: float = 0.25, source: str = "") -> RunComparison:
    """Replay a rig run's road in simulation and compare the Tables 8-10 metrics.

    Parameters
    ----------
    time : array (n,)
        Uniformly spaced sample times [s] (any origin).
    road : array (n,)
        Road (shaker) displacement z_r [m].
    body_acceleration : array (n,)
        Sprung-mass acceleration [m/s^2].
    suspension_deflection : array (n,)
        z_b - z_t [m].
    tire_load : array (n,), optional
        Tyre load [N] (static part removed by taking it about its mean).
    wheel_displacement : array (n,), optional
        z_t [m], used when ``tire_load`` is absent: load = k_t (z_t - z_r).
    controller : str
        Name for :func:`mrsuspension.control.make_controller` (default dd_smc).
    controller_params : dict, optional
        Its keyword parameters (e.g. ``design_delay``).
    vehicle, damper, actuator : optional
        Table 3, Table 3 and a 28 ms delay (Section IV's worst case) by default.
    passive_damping : bool
        Keep c_s beside the MR damper (Eq. 3; default).
    start : float
        Metrics and PSDs from this time after the record's start [s].
    dt, control_dt, engine
        Passed to :func:`mrsuspension.simulate.simulate`.
    psd_resolution : float
        Frequency resolution of the Welch PSDs [Hz].
    source : str
        Name of the record, for messages.

    Returns
    -------
    RunComparison
    """
    from .. import metrics
    from ..control import make_controller
    from ..roads import SampledRoad
    from ..simulate import Scenario, simulate

    t = finite_array("time", time)
    if t.ndim != 1 or t.size < 16:
        raise ParameterError(f"`time` must be a 1-D record of at least 16 samples (got {t.size})")
    steps = np.diff(t)
    if np.any(steps <= 0):
        raise ParameterError("`time` must increase strictly")
    h = float(np.median(steps))
    if np.max(np.abs(steps - h)) > 0.01 * h:
        k = int(np.argmax(np.abs(steps - h))) + 1
        raise ParameterError(f"`time` is not uniformly sampled (step {steps[k - 1]:g} s at sample {k}, "
                         f"median {h:g} s); resample the record before comparing")
    fs = 1.0 / h
    sig = {}
    for name, arr in (("road", road), ("body_acceleration", body_acceleration),
                      ("suspension_deflection", suspension_deflection)):
        a = finite_array(name, arr)
        if a.shape != t.shape:
            raise ParameterError(f"`{name}` must have the shape of `time` {t.shape} (got {a.shape})")
        sig[name] = a
    veh = vehicle or Vehicle()
    if tire_load is not None:
        load = finite_array("tire_load", tire_load)
    elif wheel_displacement is not None:
        zt = finite_array("wheel_displacement", wheel_displacement)
        load = veh.tire_stiffness * (zt - sig["road"])
    else:
        raise ParameterError("the rig record needs `tire_load` or `wheel_displacement` (with the road) "
                         "for the Table 10 tyre dynamic load")
    if load.shape != t.shape:
        raise ParameterError(f"`tire_load` must have the shape of `time` {t.shape} (got {load.shape})")
    # A channel that never moves is a dead sensor or an unrecorded column: a constant road
    # replays as a flat road (simulation 0), a constant response has RMS 0 (sim/test nan).
    measured = dict(sig, **({"tire_load": load} if tire_load is not None else {"wheel_displacement": zt}))
    for name, a in measured.items():
        if float(np.ptp(a)) == 0.0:
            raise ParameterError(f"`{name}` is constant (every sample {a[0]:g}); the rig channel recorded "
                                 "nothing, so the comparison would be meaningless: check the column")
    start = nonnegative("start", start, "s")
    rel = t - t[0]
    duration = float(rel[-1])
    if duration - start < 2.0:
        raise ParameterError(f"the record lasts {duration:g} s; with `start` = {start:g} s fewer than "
                         "2 s remain for the metrics -- give a longer run or a smaller --start")
    positive("psd_resolution", psd_resolution, "Hz")

    ctrl = make_controller(controller, **(controller_params or {}))
    act = actuator or Actuator(delay=0.028)
    scenario = Scenario(controller=ctrl, road=SampledRoad(rel, sig["road"] - sig["road"][0]),
                        vehicle=veh, damper=damper or SigmoidDamper(), actuator=act,
                        passive_damping=passive_damping, label=f"replay of {source or 'rig run'}")
    every = h / dt
    record_every = int(round(every)) if abs(every - round(every)) < 1e-6 and round(every) >= 1 else 1
    res = simulate(scenario, t_end=duration, dt=dt, control_dt=control_dt,
                   record_every=record_every, engine=engine)
    sim_raw = {"body_acceleration": res.body_acceleration[0],
               "suspension_deflection": res.suspension_deflection[0],
               "tire_load": res.tire_load[0], "road": res.road[0]}
    sim = {k: np.interp(rel, res.time, v) for k, v in sim_raw.items()}
    test = {"body_acceleration": sig["body_acceleration"],
            "suspension_deflection": sig["suspension_deflection"], "tire_load": load,
            "road": sig["road"] - sig["road"][0]}

    m = rel >= start
    rows = []
    for key, label, unit, scale, table in METRICS:
        a = test[key][m] - test[key][m].mean()
        b = sim[key][m] - sim[key][m].mean()
        rows.append(MetricRow(key, label, unit, table, float(metrics.rms(a)) * scale,
                              float(metrics.rms(b)) * scale))
    spectra = {}
    n_used = int(m.sum())
    resolution = max(psd_resolution, fs / n_used)
    for key in ("body_acceleration", "tire_load"):
        pt = metrics.psd(test[key][m], fs, resolution=resolution)
        ps = metrics.psd(sim[key][m], fs, resolution=resolution)
        spectra[key] = (pt.f, pt.pxx, ps.pxx)
    status = res.status[0]
    msg = (f"{controller} replay of {source or 'the rig run'}: {duration:g} s at {fs:g} Hz, "
           f"metrics from {start:g} s; simulator: {res.message[0]}")
    return RunComparison(controller, tuple(rows), rel, test, sim, spectra, start, source,
                         status == "ok", status, msg)


def comparison_table(runs) -> str:
    """Tables 8-10 in the paper's layout: one table per metric, a row per run."""
    names = {"dd_smc": "Controller I", "smc": "Controller II", "smith": "Smith compensation"}
    lines = []
    for key, label, unit, _, table in METRICS:
        lines.append(f"TABLE {table}. {label}.")
        lines.append(f"  {'Controller':<34}{'Test (' + unit + ')':>14}{'Simulation (' + unit + ')':>20}"
                     f"{'sim/test':>10}")
        for run in runs:
            row = next(r for r in run.metrics if r.key == key)
            who = names.get(run.controller, run.controller)
            if who != run.controller:
                who = f"{who} ({run.controller})"
            lines.append(f"  {who:<34}{row.test:>14.3f}{row.simulation:>20.3f}"
                         f"{row.simulation / row.test if row.test else float('nan'):>10.2f}")
        lines.append("")
    return "\n".join(lines)


def plot_psd(runs, path, *, f_max: float = 25.0):
    """PSD overlays, test against simulation: body acceleration (Fig. 23) and tyre
    dynamic load (Fig. 25). Agg backend; returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    titles = {"body_acceleration": ("Sprung mass acceleration PSD (cf. Fig. 23)", "(m/s²)²/Hz", 1.0),
              "tire_load": ("Tire dynamic load PSD (cf. Fig. 25)", "kN²/Hz", 1e-6)}
    for ax, (key, (title, unit, scale)) in zip(axes, titles.items()):
        for run in runs:
            f, pt, ps = run.psd[key]
            keep = f <= f_max
            line, = ax.semilogy(f[keep], scale * pt[keep], lw=1.1, label=f"{run.controller} test")
            ax.semilogy(f[keep], scale * ps[keep], "--", lw=1.1, color=line.get_color(),
                        label=f"{run.controller} simulation")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(unit)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    _save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- example

def rig_example(path, *, duration: float = 12.0, sample_rate: float = 500.0, seed: int = 2022,
                controller: str = "dd_smc") -> Path:
    """Write a synthetic "rig run" CSV for ``mrsuspension compare``.

    The road is the paper's rig excitation, "random road excitation with 10 mm
    amplitude and 10 Hz signal bandwidth" (Section VI-B): Gaussian noise through
    a 4th-order Butterworth low-pass at 10 Hz, scaled to 10/3 mm RMS (peaks near
    10 mm). The "rig" is the simulator with what the nominal simulation does not
    know -- a 10 % heavier body (352 kg; the paper blames "the load change of the
    vehicle" for its test-simulation gap), the asymmetric lag of the damper
    example (t95 = 21 / 27 ms) instead of a 28 ms delay -- plus sensor noise:
    0.02 m/s^2 (accelerometer), 0.05 mm (deflection), 5 N (tyre load) RMS, and
    the static tyre load (m_b + m_t) g added to the tyre-load channel.
    """
    from scipy import signal

    from ..control import make_controller
    from ..roads import SampledRoad
    from ..simulate import Scenario, simulate
    from .io import write_record

    rng = np.random.default_rng(seed)
    fs = float(sample_rate)
    n = int(round(duration * fs)) + 1
    t = np.arange(n) / fs
    sos = signal.butter(4, 10.0, fs=fs, output="sos")
    z = signal.sosfiltfilt(sos, rng.standard_normal(n + 400))[200:-200]
    z *= (10e-3 / 3.0) / z.std()
    z -= z[0]
    car = Vehicle(sprung_mass=352.0)
    scenario = Scenario(controller=make_controller(controller), road=SampledRoad(t, z),
                        vehicle=car, actuator=Actuator.from_response_times(0.021, 0.027))
    res = simulate(scenario, t_end=float(t[-1]), dt=1e-4, record_every=int(round(1 / (fs * 1e-4))),
                   engine="numba")
    res.raise_if_diverged()
    k = np.minimum(np.arange(n), res.time.size - 1)
    cols = {"time": t, "road": z,
            "body_acceleration": res.body_acceleration[0][k] + 0.02 * rng.standard_normal(n),
            "suspension_deflection": res.suspension_deflection[0][k] + 5e-5 * rng.standard_normal(n),
            "tire_load": res.tire_load[0][k] + car.static_tire_load + 5.0 * rng.standard_normal(n)}
    return write_record(
        path, cols,
        comments=[f"Synthetic rig run (mrsuspension.lab.compare.rig_example, seed {seed}): "
                  f"{controller}, band-limited random road 10 Hz / 10 mm.",
                  "The 'rig' is the simulator with a 352 kg body and the asymmetric lag "
                  "t95 = 21/27 ms, plus sensor noise;",
                  "tire_load includes the static load (m_b + m_t) g = 3531.6 N."],
        formats={"time": ".4f", "road": ".4e", "body_acceleration": ".4f",
                 "suspension_deflection": ".4e", "tire_load": ".1f"})
