"""Random-road experiment: Figs. 11-13, the Fig. 12 amplitude-frequency
characteristic, the Tables 8-10 simulation columns and the baselines."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import metrics
from ..errors import ParameterError
from ..roads import Eq22Road, FilteredNoiseRoad
from ..simulate import simulate
from .setup import ALL_CONTROLLERS, Setup, scenario

__all__ = ["RandomData", "run_random", "paper_random_road"]

#: The paper's random road: G0 = 64e-6 m^3 (ISO class B mean), v = 20 m/s.
PAPER_SPEED = 20.0
PAPER_G0 = 64e-6


def paper_random_road(setup: Setup, seed: int = 0):
    """Eq. 22 as printed, or its ISO-scaled form, per ``setup.random_road``."""
    if setup.random_road == "eq22":
        return Eq22Road(G0=PAPER_G0, speed=PAPER_SPEED, seed=seed)
    if setup.random_road == "iso":
        return FilteredNoiseRoad(Gd_n0=PAPER_G0, speed=PAPER_SPEED, seed=seed)
    raise ParameterError(f"`random_road` must be 'iso' or 'eq22' (got {setup.random_road!r})")


@dataclass(frozen=True)
class RandomData:
    """Metrics, spectra and decimated series of a random-road run.

    ``metrics[ctrl]``: body_acc_rms_m_s2 [m/s^2], deflection_rms_m [m],
    tire_deflection_rms_m [m], tire_load_rms_N [N], body_acc_weighted_rms_m_s2 [m/s^2]
    (ISO 2631-1 Wk), comfort_class, first_peak_gain_per_s2 [1/s^2] and
    first_peak_frequency_hz [Hz] of |a_b/z_r| (H1, 0.5-3 Hz), status.
    ``spectra[ctrl]``: f [Hz], transfer |a_b/z_r|, psd_body_acc, psd_tire_load.
    """

    delay: float
    setup: Setup
    controllers: tuple
    metrics: dict
    time: np.ndarray
    series: dict
    spectra: dict
    road_psd_level: float


def run_random(setup: Setup = Setup(), *, delay: float = 0.028, controllers=ALL_CONTROLLERS,
               t_end: float = 30.0, seed: int = 0, record_every: int = 10,
               skip: float = 1.0) -> RandomData:
    """Every controller on the same random road at one delay, as one batch.

    Metrics use the record from ``skip`` seconds on (the road starts at 0).
    The H1 estimate uses 10 s Welch segments (0.1 Hz resolution).
    """
    road = paper_random_road(setup, seed)
    names = tuple(controllers)
    scs = [scenario(n, road, setup, delay=delay) for n in names]
    res = simulate(scs, t_end=t_end, dt=setup.dt, control_dt=setup.control_dt, engine=setup.engine,
                   record_every=record_every)
    t = res.time
    fs = 1.0 / (t[1] - t[0])
    keep = t >= skip
    seg = int(min(10.0 * fs, keep.sum() // 2))
    out, series, spectra = {}, {}, {}
    for i, name in enumerate(names):
        a = res.body_acceleration[i, keep]
        zr = res.road[i, keep]
        tr = metrics.transfer_h1(zr, a, fs, nperseg=seg)
        pk = metrics.first_mode_peak(tr, band=(0.5, 3.0))
        f_psd, p_acc = _psd(a, fs, seg)
        _, p_load = _psd(res.tire_load[i, keep], fs, seg)
        c = metrics.comfort(a, fs)
        out[name] = {
            "body_acc_rms_m_s2": float(metrics.rms(a)),
            "deflection_rms_m": float(metrics.rms(res.suspension_deflection[i, keep])),
            "tire_deflection_rms_m": float(metrics.rms(res.tire_deflection[i, keep])),
            "tire_load_rms_N": float(metrics.rms(res.tire_load[i, keep])),
            "body_acc_weighted_rms_m_s2": float(c.weighted_rms),
            "comfort_class": " / ".join(c.labels),
            "first_peak_gain_per_s2": float(pk.value),
            "first_peak_frequency_hz": float(pk.frequency),
            "status": res.status[i],
        }
        if res.status[i] != "ok":   # a diverged run has no metric: NaN here, null in results.json
            out[name] = {k: (float("nan") if isinstance(v, float) else v) for k, v in out[name].items()}
            out[name]["comfort_class"] = None
        # Copies, not views: a view would keep every recorded channel of the batch alive.
        series[name] = {"body_acceleration": res.body_acceleration[i].copy(),
                        "suspension_deflection": res.suspension_deflection[i].copy(),
                        "tire_load": res.tire_load[i].copy(), "road": res.road[i].copy()}
        spectra[name] = {"f": tr.f, "transfer": tr.magnitude, "coherence": tr.coherence,
                         "f_psd": f_psd, "psd_body_acc": p_acc, "psd_tire_load": p_load}
    return RandomData(delay, setup, names, out, t, series, spectra, road.psd(np.array([1.0]))[0])


def _psd(y, fs, seg):
    s = metrics.psd(y, fs, nperseg=seg)
    return s.f, s.pxx
