"""Study files: a TOML description of a design study, validated, and its plan.

A study declares a base configuration (vehicle, damper, actuator, controller,
road), the axes that vary it (grids, or distributions drawn with a seed) and the
metrics to keep. :func:`load_study` parses it with the stdlib ``tomllib`` and
checks every key; :meth:`Study.plan` lists one row per scenario and
:meth:`Study.build_scenario` turns a row into a
:class:`mrsuspension.simulate.Scenario`.

Layout
------
::

    [study]                      # run settings (all optional)
    name = "robustness"
    t_end_s = 2.0                # simulate(t_end=...)
    dt_ms = 0.1                  # plant step
    control_dt_ms = 1.0          # controller sample time
    metrics_start_s = 0.0
    engine = "auto"              # "auto" (numba when available), "numba", "numpy"
    chunk_size = 16              # scenarios per task (one dask task per chunk)

    [base]
    passive_damping = true       # keep c_s beside the MR damper (Eq. 3)
    [base.vehicle]               # Vehicle(...)
    sprung_mass_kg = 320
    [base.damper]                # SigmoidDamper(...)
    [base.actuator]              # Actuator(...)
    delay_ms = 28
    [base.controller]            # make_controller(name, ...)
    name = "dd_smc"
    design_delay_ms = 28
    [base.road]                  # road class chosen by `type`
    type = "iso8608"             # bump | eq22 | filtered_noise | iso8608 | zero
    road_class = "C"
    speed_km_per_h = 72
    seed = 0

    [axes]                       # the Cartesian product of every grid axis ...
    actuator.delay_ms = [0, 10, 20, 30]                  # a grid: the values
    controller.design_delay_ms = { start = 0, stop = 30, num = 4 }  # linspace grid
    vehicle.sprung_mass_kg = { distribution = "uniform", low = 280, high = 400 }
    road.seed = { distribution = "integers", low = 0, high = 1000 }  # high excluded
    # controller.design_delay_ms = { same_as = "actuator.delay_ms" }  # a link

    [sampling]                   # ... times `samples` draws of the distribution axes
    samples = 4
    seed = 1

    [metrics]
    keep = ["body_acc_rms_m_s2", "tire_load_rms_N"]   # default: all of summary.RUNNING_METRICS

Units
-----
Every dimensional key carries its unit as a suffix; the value is converted to
SI before it reaches the dataclasses. A key without its unit, or with a unit
of the wrong kind (``delay_kg``), is rejected with the accepted spellings.

==================  ===================================  ==========================
quantity            suffixes (factor to SI)              parameters
==================  ===================================  ==========================
time                ``_s``, ``_ms`` (1e-3)               delays, time constants,
                                                         t_end, dt, bump start
mass                ``_kg``                              sprung/unsprung mass
stiffness           ``_N_per_m``, ``_kN_per_m`` (1e3)    spring, tyre stiffness
damping             ``_Ns_per_m``                        passive_damping, c2,
                                                         sky/ground damping
speed               ``_m_per_s``, ``_km_per_h`` (1/3.6)  road speed
length              ``_m``, ``_cm`` (1e-2), ``_mm``      bump height/length
force               ``_N``, ``_kN`` (1e3)                f0, c1
current             ``_A``                               max_current, current
others              ``_s_per_m`` (a), ``_per_s`` (k0),
                    ``_N_per_A`` (b1), ``_Ns_per_m_per_A`` (b2),
                    ``_m3`` (G0, Gd_n0), ``_Hz`` (g0),
                    ``_per_m`` (n0, n00, n_min, n_max)
dimensionless       no suffix                            alpha, beta, mu, H, K,
                                                         q_*, r, blend, waviness
==================  ===================================  ==========================

Integers (``seed``, ``n_harmonics``, ``chunk_size``), strings (``name``,
``type``, ``road_class``, ``method``, ``reading``) and booleans carry no unit.

Scenario order: the grid axes vary in declaration order, the first slowest;
the ``samples`` draws are innermost. Each distribution axis draws from its own
generator ``numpy.random.default_rng(SeedSequence([seed, crc32(key)]))``, so
adding an axis does not change the draws of the others.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
import warnings
import zlib
from dataclasses import dataclass, field, fields
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._validate import renamed
from ..control import CONTROLLER_NAMES, make_controller
from ..errors import ParameterError, ParameterTypeError, StudyFileError
from ..params import Actuator, SigmoidDamper, Vehicle
from .. import roads as _roads
from ..summary import METRIC_UNITS  # SI unit of each running metric (the one table)

__all__ = ["Study", "Axis", "Plan", "load_study", "parse_study", "UNITS", "ENGINE_OPTIONS",
           "DEFAULT_CHUNK_SIZE", "METRIC_UNITS", "study_to_toml"]

#: Quantity -> {suffix: factor to SI}; factors are exact fractions so that
#: 28 ms becomes 0.028 s, not 0.028000000000000004 s.
UNITS: dict[str, dict[str, Fraction]] = {
    "time": {"s": Fraction(1), "ms": Fraction(1, 1000)},
    "mass": {"kg": Fraction(1)},
    "stiffness": {"N_per_m": Fraction(1), "kN_per_m": Fraction(1000)},
    "damping": {"Ns_per_m": Fraction(1)},
    "speed": {"m_per_s": Fraction(1), "km_per_h": Fraction(10, 36)},
    "length": {"m": Fraction(1), "cm": Fraction(1, 100), "mm": Fraction(1, 1000)},
    "force": {"N": Fraction(1), "kN": Fraction(1000)},
    "current": {"A": Fraction(1)},
    "inverse time": {"per_s": Fraction(1)},
    "inverse speed": {"s_per_m": Fraction(1)},
    "force per current": {"N_per_A": Fraction(1)},
    "damping per current": {"Ns_per_m_per_A": Fraction(1)},
    "roughness": {"m3": Fraction(1)},
    "frequency": {"Hz": Fraction(1)},
    "spatial frequency": {"per_m": Fraction(1)},
}
_PLAIN = ("number", "int", "text", "bool", "vector")   # kinds without a unit

ENGINE_OPTIONS = ("auto", "numba", "numpy")
#: Most values one grid axis may hold (the whole grid is bounded by ``--max-steps``).
MAX_AXIS_VALUES = 1_000_000
DEFAULT_CHUNK_SIZE = 16


_STUDY_PARAMS = {"name": "text", "description": "text", "t_end": "time", "dt": "time",
                 "control_dt": "time", "metrics_start": "time", "engine": "text",
                 "chunk_size": "int"}
_STUDY_DEFAULTS = {"name": "study", "description": "", "t_end": 3.0, "dt": 1e-4,
                   "control_dt": 1e-3, "metrics_start": 0.0, "engine": "auto",
                   "chunk_size": DEFAULT_CHUNK_SIZE}

_VEHICLE = {"sprung_mass": "mass", "unsprung_mass": "mass", "spring_stiffness": "stiffness",
            "tire_stiffness": "stiffness", "passive_damping": "damping"}
_DAMPER = {"a": "inverse speed", "k0": "inverse time", "f0": "force", "b1": "force per current",
           "b2": "damping per current", "c1": "force", "c2": "damping", "max_current": "current",
           "offset": "text"}
_ACTUATOR = {"delay": "time", "reading": "text", "rise_time_constant": "time",
             "fall_time_constant": "time", "rise_t95": "time", "fall_t95": "time",
             "max_delay": "time"}
_CONTROLLER_FIELD_KINDS = {"design_delay": "time", "sky_damping": "damping",
                           "ground_damping": "damping", "current": "current",
                           "H": "vector", "K": "vector"}
_ROAD_TYPES = _roads.ROAD_TYPES   # the one table of road types (roads.py)
_ROAD_FIELD_KINDS = {"speed": "speed", "seed": "int", "road_class": "text", "method": "text",
                     "initial": "text", "height": "length", "length": "length", "start": "time",
                     "G0": "roughness", "Gd_n0": "roughness", "g0": "frequency",
                     "n0": "spatial frequency", "n00": "spatial frequency",
                     "n_min": "spatial frequency", "n_max": "spatial frequency",
                     "n_harmonics": "int", "waviness": "number"}
_SECTIONS = ("vehicle", "damper", "actuator", "controller", "road")
_TOP = ("study", "base", "axes", "sampling", "metrics")
_DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                  "lognormal": ("mean", "sigma"), "integers": ("low", "high"),
                  "choice": ("values",)}


def _fail(msg: str) -> StudyFileError:
    return StudyFileError(msg)


def _controller_params(name: str) -> dict[str, str]:
    ctrl = make_controller(name)
    out = {"name": "text"}
    for f in fields(ctrl):
        if f.name == "variant":
            continue
        out[f.name] = _CONTROLLER_FIELD_KINDS.get(f.name, "number")
    return out


def _road_params(road_type: str) -> dict[str, str]:
    out = {"type": "text"}
    for f in fields(_ROAD_TYPES[road_type]):
        out[f.name] = _ROAD_FIELD_KINDS.get(f.name, "number")
    return out


def _spellings(param: str, kind: str) -> str:
    if kind in _PLAIN:
        return param
    return " or ".join(f"{param}_{u}" for u in UNITS[kind])


def _known(params: Mapping[str, str]) -> str:
    return ", ".join(_spellings(p, k) for p, k in params.items())


@dataclass(frozen=True)
class _Key:
    """A resolved key: ``param`` of ``kind`` written with ``unit`` (factor ``scale`` to SI)."""

    path: str      # "actuator.delay_ms", as written
    section: str   # "actuator" ("" for scenario-level keys such as passive_damping)
    param: str     # "delay"
    kind: str      # "time", "int", "text", ...
    unit: str      # "ms" ("" when plain)
    scale: Fraction


def _resolve_key(path: str, section: str, key: str, params: Mapping[str, str]) -> _Key:
    """Split ``key`` into a parameter name and a unit suffix, or raise naming it."""
    for param in sorted(params, key=len, reverse=True):
        kind = params[param]
        if key == param:
            if kind not in _PLAIN:
                raise _fail(f"`{path}` needs a unit: {param} is a {kind}; write "
                            f"{_spellings(param, kind)}")
            return _Key(path, section, param, kind, "", Fraction(1))
        if key.startswith(param + "_"):
            unit = key[len(param) + 1:]
            if kind in _PLAIN:
                raise _fail(f"`{path}`: {param} takes no unit (got `_{unit}`); write {param}")
            if unit not in UNITS[kind]:
                raise _fail(f"`{path}`: wrong unit `{unit}` -- {param} is a {kind}; write "
                            f"{_spellings(param, kind)}")
            return _Key(path, section, param, kind, unit, UNITS[kind][unit])
    where = f"[{path.rsplit('.', 1)[0]}]" if "." in path else "this table"
    raise _fail(f"unknown key `{path}`; keys allowed in {where}: {_known(params)}")


def _check_value(k: _Key, value: Any) -> Any:
    """Type-check one value of key ``k`` (as written, before unit conversion)."""
    if k.kind == "text":
        if not isinstance(value, str):
            raise _fail(f"`{k.path}` must be a string (got {value!r})")
        return value
    if k.kind == "bool":
        if not isinstance(value, bool):
            raise _fail(f"`{k.path}` must be true or false (got {value!r})")
        return value
    if k.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(f"`{k.path}` must be an integer (got {value!r})")
        return value
    if k.kind == "vector":
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise _fail(f"`{k.path}` must be a list of numbers (got {value!r})")
        return [float(v) for v in value]
    if not _is_number(value):
        raise _fail(f"`{k.path}` must be a number{' in ' + k.unit if k.unit else ''} (got {value!r})")
    v = float(value)
    if not math.isfinite(v):
        raise _fail(f"`{k.path}` must be finite (got {value!r})")
    return v


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


#: (section, parameter) -> kind of the one plausibility table (``_validate.PLAUSIBLE``).
_PLAUSIBLE_KINDS = {("road", "speed"): "speed", ("vehicle", "sprung_mass"): "sprung_mass",
                    ("vehicle", "unsprung_mass"): "unsprung_mass",
                    ("vehicle", "spring_stiffness"): "stiffness",
                    ("vehicle", "tire_stiffness"): "stiffness",
                    ("vehicle", "passive_damping"): "damping",
                    ("actuator", "delay"): "delay"}   # (its own message would say "give seconds")


def _to_si(k: _Key, value: Any) -> Any:
    if k.kind in ("text", "bool", "int", "vector"):
        return tuple(value) if k.kind == "vector" else value
    if k.scale == 1:
        v = float(value)
    else:
        # value * num / den, rounded once: 28 ms -> 0.028 exactly as a literal would be.
        v = float(value) * k.scale.numerator / k.scale.denominator
    kind = _PLAUSIBLE_KINDS.get((k.section, k.param))
    if kind is not None:
        from .._validate import PLAUSIBLE
        hi, unit = PLAUSIBLE[kind][1], PLAUSIBLE[kind][2]
        if v > hi:       # (the model refuses values below its range, per scenario)
            raise _fail(f"`{k.path}` = {value!r} ({v:g} {unit}) is implausible for a road vehicle "
                        f"(limit {hi:.4g} {unit})")
    return v


@dataclass(frozen=True)
class Axis:
    """One axis of a study.

    Attributes
    ----------
    key : str
        Dotted key as written, e.g. ``"actuator.delay_ms"``; also the column
        name in the results.
    section, param, kind, unit : str
        Target section, parameter, quantity and unit suffix.
    mode : {"grid", "distribution", "link"}
    values : tuple
        Grid values (study units), or the choices of ``distribution="choice"``.
    distribution : str
        "uniform", "normal", "lognormal", "integers" or "choice".
    arguments : tuple of (name, float)
        Distribution arguments in study units.
    link : str
        For ``same_as``: the key whose SI value this parameter copies.
    """

    key: str
    section: str
    param: str
    kind: str
    unit: str
    scale: Fraction
    mode: str
    values: tuple = ()
    distribution: str = ""
    arguments: tuple = ()
    link: str = ""

    def to_si(self, value: Any) -> Any:
        return _to_si(_Key(self.key, self.section, self.param, self.kind, self.unit, self.scale), value)

    def draw(self, n: int, seed: int) -> np.ndarray:
        """``n`` values of a distribution axis (study units), reproducible from ``seed``."""
        ss = np.random.SeedSequence([int(seed), zlib.crc32(self.key.encode())])
        rng = np.random.default_rng(ss)
        a = dict(self.arguments)
        d = self.distribution
        if d == "uniform":
            return rng.uniform(a["low"], a["high"], n)
        if d == "normal":
            return rng.normal(a["mean"], a["std"], n)
        if d == "lognormal":
            return rng.lognormal(a["mean"], a["sigma"], n)
        if d == "integers":
            return rng.integers(int(a["low"]), int(a["high"]), n, dtype=np.int64)
        if d == "choice":
            idx = rng.integers(0, len(self.values), n)
            return _column([self.values[i] for i in idx], self.kind)
        raise AssertionError(d)  # unreachable: validated at parse time


def _column(values: list, kind: str) -> np.ndarray:
    if kind == "text":
        return np.array(values, dtype=object)
    if kind == "bool":
        return np.array(values, dtype=bool)
    if kind == "int":
        return np.array(values, dtype=np.int64)
    return np.array(values, dtype=float)


@dataclass(frozen=True)
class Plan:
    """One row per scenario: its index, its draw, and every axis value (study units).

    Attributes
    ----------
    n : int
        Number of scenarios.
    columns : dict of ndarray (n,)
        ``"scenario"``, ``"sample"`` and one column per axis key.
    chunks : tuple of (start, stop)
        Scenario ranges, one dask task each; fixed by the study alone so that
        every executor and every resume computes the same batches.
    """

    n: int
    columns: dict
    chunks: tuple

    def rows(self, start: int, stop: int) -> dict:
        """The columns of scenarios ``start .. stop-1``."""
        return {k: v[start:stop] for k, v in self.columns.items()}


@dataclass(frozen=True)
class Study:
    """A validated study (see the module docstring for the file format).

    Attributes
    ----------
    name, description : str
    t_end, dt, control_dt, metrics_start : float
        Simulation settings [s].
    engine : {"auto", "numba", "numpy"}
    chunk_size : int
        Scenarios per task.
    base : dict
        Section -> {parameter: SI value}; ``base[""]`` holds scenario-level
        keys (``passive_damping``).
    base_keys : dict
        Section -> {key as written: value as written} (for reproduction files).
    axes : tuple of Axis
    samples, seed : int
        Draws of the distribution axes per grid point, and their seed.
    metrics : tuple of str
        Running metrics kept in the results.
    digest : str
        SHA-256 of the parsed study (canonical JSON): a resume must match it.
    source : str
        The study file's text.
    """

    name: str
    description: str
    t_end: float
    dt: float
    control_dt: float
    metrics_start: float
    engine: str
    chunk_size: int
    base: dict
    base_keys: dict
    axes: tuple
    samples: int
    seed: int
    metrics: tuple
    digest: str
    source: str = field(default="", repr=False, compare=False)
    study_keys: dict = field(default_factory=dict, repr=False)

    # -- the plan -----------------------------------------------------------
    @property
    def grid_axes(self) -> tuple:
        return tuple(a for a in self.axes if a.mode == "grid")

    @property
    def n_scenarios(self) -> int:
        return math.prod(len(a.values) for a in self.grid_axes) * self.samples

    def plan(self) -> Plan:
        """Every scenario's axis values, and the chunks (see :class:`Plan`)."""
        grid = self.grid_axes
        n_grid = math.prod(len(a.values) for a in grid)
        n = n_grid * self.samples
        cols: dict[str, np.ndarray] = {
            "scenario": np.arange(n, dtype=np.int64),
            "sample": np.tile(np.arange(self.samples, dtype=np.int64), n_grid),
        }
        if grid:
            combos = list(itertools.product(*(a.values for a in grid)))
            for j, a in enumerate(grid):
                cols[a.key] = np.repeat(_column([c[j] for c in combos], a.kind), self.samples)
        for a in self.axes:
            if a.mode == "distribution":
                cols[a.key] = a.draw(n, self.seed)
        by_key = {a.key: a for a in self.axes}
        for a in self.axes:
            if a.mode == "link":
                src = by_key.get(a.link)
                if src is not None:
                    si = [src.to_si(_plain(v)) for v in cols[a.link]]
                else:
                    sec, par = dict(a.arguments)["section"], dict(a.arguments)["param"]
                    si = [self.base[sec][par]] * n
                cols[a.key] = np.array([_from_si(v, a.scale) for v in si], dtype=float)
        size = self.chunk_size
        chunks = tuple((s, min(s + size, n)) for s in range(0, n, size))
        return Plan(n=n, columns=cols, chunks=chunks)

    # -- scenarios ------------------------------------------------------------
    def resolved(self, row: Mapping[str, Any]) -> dict:
        """Section -> {parameter: SI value} for one plan row (base updated by the axes)."""
        conf = {s: dict(v) for s, v in self.base.items()}
        for a in self.axes:
            value = row[a.key]
            if isinstance(value, np.generic):
                value = value.item()
            conf.setdefault(a.section, {})[a.param] = a.to_si(value)
        return conf

    def build_scenario(self, row: Mapping[str, Any]):
        """The :class:`~mrsuspension.simulate.Scenario` of one plan row.

        Raises
        ------
        StudyFileError
            When the parameters are rejected by a dataclass; the message gives
            the scenario's axis values.
        """
        from ..simulate import Scenario

        conf = self.resolved(row)
        try:
            vehicle = Vehicle(**conf["vehicle"])
            damper = SigmoidDamper(**conf["damper"])
            act = dict(conf["actuator"])
            rise, fall = act.pop("rise_t95", None), act.pop("fall_t95", None)
            if rise is not None or fall is not None:
                actuator = Actuator.from_response_times(rise or 0.0, fall or 0.0, **act)
            else:
                actuator = Actuator(**act)
            ctrl = dict(conf["controller"])
            controller = make_controller(ctrl.pop("name"), **ctrl)
            road_conf = dict(conf["road"])
            road = _ROAD_TYPES[road_conf.pop("type")](**road_conf)
            return Scenario(controller=controller, road=road, vehicle=vehicle, damper=damper,
                            actuator=actuator,
                            passive_damping=conf[""].get("passive_damping", True),
                            label=f"scenario {int(row.get('scenario', 0))}")
        except StudyFileError:
            raise
        except (ValueError, TypeError) as exc:
            where = ", ".join(f"{a.key} = {_plain(row[a.key])!r}" for a in self.axes) or "the base"
            raise _fail(f"scenario {int(row.get('scenario', 0))} ({where}): {exc}") from None

    def scenario_config(self, row: Mapping[str, Any]) -> dict:
        """A study file (as a dict) that runs exactly this row as a study of one scenario.

        Base keys as written, the row's axis values written with the axis's
        own key; no axes, no sampling. :func:`study_to_toml` renders it.
        """
        base = {s: dict(v) if isinstance(v, dict) else v for s, v in self.base_keys.items()}
        for a in self.axes:
            sec = base if a.section == "" else base.setdefault(a.section, {})
            for k in [k for k in sec if not isinstance(sec[k], dict) and _param_of(self, a.section, k) == a.param]:
                del sec[k]
            sec[a.key.split(".", 1)[1] if "." in a.key else a.key] = _plain(row[a.key])
        study = dict(self.study_keys)
        study["name"] = f"{self.name}-scenario-{int(row.get('scenario', 0))}"
        study["chunk_size"] = 1
        out = {"study": study, "base": {}}
        out["base"].update({k: v for k, v in base.items() if not isinstance(v, dict)})
        out["base"].update({k: v for k, v in base.items() if isinstance(v, dict)})
        if tuple(self.metrics) != tuple(METRIC_UNITS):
            out["metrics"] = {"keep": list(self.metrics)}
        return out


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _from_si(v: float, scale: Fraction) -> float:
    return float(v) if scale == 1 else float(v) * scale.denominator / scale.numerator


def _param_of(study: Study, section: str, key: str) -> str | None:
    for p in sorted(study.base.get(section, {}), key=len, reverse=True):
        if key == p or key.startswith(p + "_"):
            return p
    return None


# ---------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------
def load_study(path: str | Path) -> Study:
    """Read and validate a study file.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    StudyFileError
        For a TOML syntax error, an unknown key, a wrong unit, an empty axis,
        a bad distribution or parameters a dataclass rejects; the message
        names the key.
    """
    from .._files import read_text, require_file
    path = require_file(path, "study file")      # a directory is named as one
    text = read_text(path, "study file")
    return parse_study(text, source_name=str(path))


def parse_study(text_or_data: str | Mapping, *, source_name: str = "<study>") -> Study:
    """Validate a study given as TOML text or as an already parsed mapping."""
    if isinstance(text_or_data, str):
        text = text_or_data
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise _fail(f"{source_name} is not valid TOML: {exc}") from None
    else:
        data = dict(text_or_data)
        try:
            text = study_to_toml(data)   # stored beside the results, so the sweep documents itself
        except (TypeError, ValueError) as exc:
            raise _fail(f"{source_name}: {exc}") from None

    for k in data:
        if k not in _TOP:
            raise _fail(f"unknown table `{k}`; a study has [study], [base], [axes], "
                        "[sampling] and [metrics]")
    for k in _TOP:
        if k in data and not isinstance(data[k], dict):
            raise _fail(f"`{k}` must be a table ([{k}])")

    # [study]
    settings = dict(_STUDY_DEFAULTS)
    study_keys = {}
    for key, value in data.get("study", {}).items():
        k = _resolve_key(f"study.{key}", "study", key, _STUDY_PARAMS)
        settings[k.param] = _to_si(k, _check_value(k, value))
        study_keys[key] = value
    if settings["engine"] not in ENGINE_OPTIONS:
        raise _fail(f"`study.engine` must be one of {', '.join(ENGINE_OPTIONS)} "
                    f"(got {settings['engine']!r})")
    if settings["chunk_size"] < 1:
        raise _fail(f"`study.chunk_size` must be a positive integer (got {settings['chunk_size']})")
    for p in ("t_end", "dt", "control_dt"):
        if settings[p] <= 0:
            raise _fail(f"`study.{p}` must be positive (got {settings[p]:g} s)")
    if settings["metrics_start"] < 0:
        raise _fail(f"`study.metrics_start` must be non-negative (got {settings['metrics_start']:g} s)")
    if settings["metrics_start"] >= settings["t_end"]:
        raise _fail(f"`study.metrics_start` ({settings['metrics_start']:g} s) must be before `study.t_end` "
                    f"({settings['t_end']:g} s): no sample would enter the metrics; lower it or raise t_end")
    if settings["control_dt"] > settings["t_end"]:      # as simulate's --control-dt and --t-end
        raise _fail(f"`study.control_dt` ({settings['control_dt']:g} s) must not exceed `study.t_end` "
                    f"({settings['t_end']:g} s): the law would sample once; give the controller sample time, "
                    "e.g. control_dt_ms = 1.0")
    try:
        from ..simulate.scenario import make_grid
        make_grid(settings["t_end"], settings["dt"], settings["control_dt"], 1, exact=True)
    except ValueError as exc:     # its names are the study's keys
        raise _fail("[study]: " + renamed(str(exc), {k: f"study.{k}" for k in ("t_end", "dt", "control_dt")})) \
            from None

    # [base] and [axes]: first learn which controllers and roads are in play,
    # since they decide which keys are allowed.
    base_raw = data.get("base", {})
    axes_raw = _flatten_axes(data.get("axes", {}))
    for key in base_raw:
        if key not in _SECTIONS and key != "passive_damping":
            raise _fail(f"unknown key `base.{key}`; [base] holds passive_damping and the tables "
                        f"{', '.join('[base.' + s + ']' for s in _SECTIONS)}")
    for s in _SECTIONS:
        if s in base_raw and not isinstance(base_raw[s], dict):
            raise _fail(f"`base.{s}` must be a table ([base.{s}])")
    ctrl_names = _names_in_play(base_raw, axes_raw, "controller", "name", CONTROLLER_NAMES)
    road_types = _names_in_play(base_raw, axes_raw, "road", "type", tuple(_ROAD_TYPES))
    if not ctrl_names:
        raise _fail(f"`base.controller.name` is required; choose one of {', '.join(CONTROLLER_NAMES)}")
    if not road_types:
        raise _fail(f"`base.road.type` is required; choose one of {', '.join(_ROAD_TYPES)}")
    params_of = {
        "": {"passive_damping": "bool"},
        "vehicle": _VEHICLE, "damper": _DAMPER, "actuator": _ACTUATOR,
        "controller": _common_params([_controller_params(n) for n in ctrl_names], "controller",
                                     ctrl_names, "name"),
        "road": _common_params([_road_params(t) for t in road_types], "road", road_types, "type"),
    }

    base: dict[str, dict] = {s: {} for s in ("",) + _SECTIONS}
    base_keys: dict[str, Any] = {}
    for s in ("",) + _SECTIONS:
        table = {"passive_damping": base_raw["passive_damping"]} if s == "" and "passive_damping" in base_raw \
            else ({} if s == "" else base_raw.get(s, {}))
        seen: dict[str, str] = {}
        for key, value in table.items():
            path = f"base.{key}" if s == "" else f"base.{s}.{key}"
            k = _resolve_key(path, s, key, params_of[s])
            if k.param in seen:
                raise _fail(f"`{path}` sets {k.param} again (already set by `{seen[k.param]}`); keep one")
            seen[k.param] = path
            base[s][k.param] = _to_si(k, _check_value(k, value))
            if s == "":
                base_keys[key] = value
            else:
                base_keys.setdefault(s, {})[key] = value
    for s in _SECTIONS:
        base_keys.setdefault(s, {})

    # [axes]
    axes: list[Axis] = []
    seen_axis: dict[tuple, str] = {}
    for path, section, key, spec in axes_raw:
        k = _resolve_key(f"axes.{path}", section, key, params_of[section])
        if (section, k.param) in seen_axis:
            raise _fail(f"`axes.{path}` varies {k.param} again (already `axes.{seen_axis[section, k.param]}`)")
        seen_axis[section, k.param] = path
        axes.append(_parse_axis(k, path, spec))
    axes = [_check_link(a, axes, base, params_of) if a.mode == "link" else a for a in axes]

    # [sampling]
    sampling = data.get("sampling", {})
    for key in sampling:
        if key not in ("samples", "seed"):
            raise _fail(f"unknown key `sampling.{key}`; [sampling] holds samples and seed")
    has_dist = any(a.mode == "distribution" for a in axes)
    samples = sampling.get("samples", 1 if not has_dist else None)
    seed = sampling.get("seed", None)
    if has_dist:
        if samples is None:
            raise _fail("`sampling.samples` is required with distribution axes "
                        "(draws per grid point)")
        if seed is None:
            raise _fail("`sampling.seed` is required with distribution axes (it makes the draws "
                        "reproducible)")
    elif "samples" in sampling and samples != 1:
        raise _fail("`sampling.samples` needs at least one distribution axis; the grid alone "
                    "would repeat identical scenarios")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise _fail(f"`sampling.samples` must be a positive integer (got {samples!r})")
    seed = 0 if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(f"`sampling.seed` must be a non-negative integer (got {seed!r})")

    # [metrics]
    from ..summary import RUNNING_METRICS, metric_key
    SUMMARY_KEYS = tuple(RUNNING_METRICS)
    mdata = data.get("metrics", {})
    for key in mdata:
        if key != "keep":
            raise _fail(f"unknown key `metrics.{key}`; [metrics] holds keep")
    keep = mdata.get("keep", list(SUMMARY_KEYS))
    if not isinstance(keep, list) or not keep or not all(isinstance(m, str) for m in keep):
        raise _fail(f"`metrics.keep` must be a non-empty list of metric names from "
                    f"{', '.join(SUMMARY_KEYS)} (got {keep!r})")
    for m in keep:
        try:
            metric_key(m)
        except ValueError as exc:
            raise _fail(f"`metrics.keep`: {exc}") from None
    if len(set(keep)) != len(keep):
        raise _fail("`metrics.keep` lists a metric twice")

    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()
    study = Study(name=settings["name"], description=settings["description"],
                  t_end=settings["t_end"], dt=settings["dt"], control_dt=settings["control_dt"],
                  metrics_start=settings["metrics_start"], engine=settings["engine"],
                  chunk_size=settings["chunk_size"], base=base, base_keys=base_keys,
                  axes=tuple(axes), samples=samples, seed=seed, metrics=tuple(keep),
                  digest=digest, source=text, study_keys=study_keys)
    _check_scenarios(study)
    return study


def _flatten_axes(axes: Mapping) -> list[tuple[str, str, str, Any]]:
    """(path, section, key, spec) for ``a.b = spec`` and ``"a.b" = spec`` alike."""
    out = []
    for k, v in axes.items():
        if "." in k:
            section, key = k.split(".", 1)
            items = [(section, key, v)]
        elif k == "passive_damping":
            items = [("", k, v)]
        elif k in _SECTIONS:
            if not isinstance(v, dict):
                raise _fail(f"`axes.{k}` must hold axes such as axes.{k}.<parameter> = [...]")
            items = [(k, key, spec) for key, spec in v.items()]
        else:
            name = f"{k}.{next(iter(v))}" if isinstance(v, dict) and v else k
            raise _fail(f"unknown axis `axes.{name}`; axes are written section.parameter, with the "
                        f"sections {', '.join(_SECTIONS)} (or passive_damping)")
        for section, key, spec in items:
            if section not in _SECTIONS and section != "":
                raise _fail(f"unknown axis `axes.{section}.{key}`; sections: {', '.join(_SECTIONS)}")
            path = key if section == "" else f"{section}.{key}"
            out.append((path, section, key, spec))
    return out


def _names_in_play(base_raw, axes_raw, section, key, valid) -> tuple:
    names = []
    given = base_raw.get(section, {}).get(key) if isinstance(base_raw.get(section), dict) else None
    if given is not None:
        names.append(given)
    for path, s, k, spec in axes_raw:
        if s == section and k == key:
            names = []
            vals = spec if isinstance(spec, list) else (spec.get("values") if isinstance(spec, dict) else None)
            if not isinstance(vals, list) or not vals:
                raise _fail(f"`axes.{path}` must be a non-empty list of {key}s "
                            f"from {', '.join(valid)}")
            names.extend(vals)
    for n in names:
        if n not in valid:
            raise _fail(f"`{section}.{key}` {n!r} is unknown; choose one of {', '.join(valid)}")
    return tuple(dict.fromkeys(names))


def _common_params(tables: list[dict], section: str, names: tuple, key: str) -> dict:
    """Keys allowed for every controller (road) in play; with none in play, just the selector."""
    if not tables:
        return {key: "text"}
    common = {p: k for p, k in tables[0].items() if all(p in t for t in tables[1:])}
    return common


def _parse_axis(k: _Key, path: str, spec: Any) -> Axis:
    where = f"axes.{path}"
    common = dict(key=path, section=k.section, param=k.param, kind=k.kind, unit=k.unit,
                  scale=k.scale)
    if k.kind == "vector":
        raise _fail(f"`{where}`: {k.param} is a vector; axes over vectors are not supported")
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise _fail(f"`{where}` must be a list of values, a table {{start, stop, num}}, "
                    f"{{distribution = ...}} or {{same_as = ...}} (got {spec!r})")
    if "same_as" in spec:
        extra = set(spec) - {"same_as"}
        if extra:
            raise _fail(f"`{where}`: unknown key(s) {sorted(extra)} beside same_as")
        if not isinstance(spec["same_as"], str):
            raise _fail(f"`{where}.same_as` must name another key, e.g. \"actuator.delay_ms\"")
        return Axis(mode="link", link=spec["same_as"], **common)
    if "distribution" in spec:
        d = spec["distribution"]
        if d not in _DISTRIBUTIONS:
            raise _fail(f"`{where}.distribution` {d!r} is unknown; choose one of "
                        f"{', '.join(_DISTRIBUTIONS)}")
        need = _DISTRIBUTIONS[d]
        extra = set(spec) - {"distribution", *need}
        if extra:
            raise _fail(f"`{where}`: unknown key(s) {sorted(extra)} for distribution {d!r}; "
                        f"it takes {', '.join(need)}")
        missing = [p for p in need if p not in spec]
        if missing:
            raise _fail(f"`{where}`: distribution {d!r} needs {', '.join(need)} "
                        f"(missing {', '.join(missing)})")
        if d == "choice":
            values = _grid_values(k, where + ".values", spec["values"])
            return Axis(mode="distribution", distribution=d, values=values, **common)
        if k.kind in ("text", "bool"):
            raise _fail(f"`{where}`: {k.param} is a {'string' if k.kind == 'text' else 'boolean'}; "
                        "use a list or distribution = \"choice\"")
        args = {}
        for p in need:
            v = spec[p]
            if not _is_number(v) or not math.isfinite(float(v)):
                raise _fail(f"`{where}.{p}` must be a finite number (got {v!r})")
            args[p] = float(v)
        if d == "integers":
            if k.kind != "int":
                raise _fail(f"`{where}`: distribution \"integers\" is for integer parameters "
                            f"such as road.seed; {k.param} is a {k.kind}")
            if not all(float(a).is_integer() for a in args.values()) or args["high"] <= args["low"]:
                raise _fail(f"`{where}`: integers needs whole numbers low < high (high excluded; "
                            f"got low={spec['low']!r}, high={spec['high']!r})")
        elif k.kind == "int":
            raise _fail(f"`{where}`: {k.param} is an integer; use a list or "
                        "distribution = \"integers\"")
        if d == "uniform" and not args["high"] > args["low"]:
            raise _fail(f"`{where}`: uniform needs low < high (got low={args['low']:g}, "
                        f"high={args['high']:g})")
        if d == "normal" and not args["std"] > 0:
            raise _fail(f"`{where}.std` must be positive (got {args['std']:g})")
        if d == "lognormal" and not args["sigma"] > 0:
            raise _fail(f"`{where}.sigma` must be positive (got {args['sigma']:g})")
        return Axis(mode="distribution", distribution=d, arguments=tuple(args.items()), **common)
    if "values" in spec:
        extra = set(spec) - {"values"}
        if extra:
            raise _fail(f"`{where}`: unknown key(s) {sorted(extra)} beside values")
        return Axis(mode="grid", values=_grid_values(k, where, spec["values"]), **common)
    if {"start", "stop", "num"} <= set(spec):
        extra = set(spec) - {"start", "stop", "num"}
        if extra:
            raise _fail(f"`{where}`: unknown key(s) {sorted(extra)} beside start, stop, num")
        if k.kind not in ("number",) and k.kind in _PLAIN:
            raise _fail(f"`{where}`: {k.param} is a {k.kind}; give a list of values")
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise _fail(f"`{where}.num` must be a positive integer (got {num!r}); an axis cannot be empty")
        if num > MAX_AXIS_VALUES:
            raise _fail(f"`{where}.num` = {num} values is more than {MAX_AXIS_VALUES} on one axis; "
                        "use fewer (a sweep of that size would not finish)")
        for p in ("start", "stop"):
            if not _is_number(spec[p]) or not math.isfinite(float(spec[p])):
                raise _fail(f"`{where}.{p}` must be a finite number (got {spec[p]!r})")
        values = np.linspace(float(spec["start"]), float(spec["stop"]), num).tolist()
        if len(set(values)) != len(values):
            raise _fail(f"`{where}` = {{start = {spec['start']!r}, stop = {spec['stop']!r}, num = {num}}} "
                        "repeats a value (start equals stop); use num = 1 or different ends")
        return Axis(mode="grid", values=tuple(values), **common)
    raise _fail(f"`{where}`: unknown axis form with keys {sorted(spec)}; use a list, "
                "{start, stop, num}, {distribution = ...} or {same_as = ...}")


def _grid_values(k: _Key, where: str, values: Any) -> tuple:
    if not isinstance(values, list):
        raise _fail(f"`{where}` must be a list (got {values!r})")
    if not values:
        raise _fail(f"axis `{where}` is empty; give at least one value")
    out = []
    for v in values:
        try:
            out.append(_check_value(_Key(where, k.section, k.param, k.kind, k.unit, k.scale), v))
        except StudyFileError as exc:
            raise _fail(f"{exc} in axis values {values!r}") from None
    if len(set(out)) != len(out):
        raise _fail(f"axis `{where}` repeats a value ({values!r}); each value once")
    return tuple(out)


def _check_link(a: Axis, axes: list, base: dict, params_of: dict) -> Axis:
    """Validate a ``same_as`` link and record the parameter it copies."""
    where = f"axes.{a.key}.same_as"
    section, _, key = a.link.partition(".")
    if section not in params_of or section == "" or not key:
        raise _fail(f"`{where}` = {a.link!r} must be section.key, e.g. \"actuator.delay_ms\"")
    src = _resolve_key(a.link, section, key, params_of[section])
    if src.kind != a.kind or a.kind in _PLAIN:
        raise _fail(f"`{where}`: {a.link} is a {src.kind} but {a.param} is a {a.kind}; "
                    "a link copies a quantity of the same kind")
    target = next((b for b in axes if b.section == section and b.param == src.param), None)
    if target is not None and target.mode == "link":
        raise _fail(f"`{where}`: {a.link} is itself a link; link to the axis it follows")
    if target is None and src.param not in base[section]:
        raise _fail(f"`{where}`: {a.link} is neither an axis nor set in [base.{section}]")
    return Axis(key=a.key, section=a.section, param=a.param, kind=a.kind, unit=a.unit,
                scale=a.scale, mode="link", link=a.link if target is None else target.key,
                arguments=(("section", section), ("param", src.param)))


#: Most scenarios one study may hold (split a larger one into several studies).
MAX_SCENARIOS = 1_000_000
#: Studies up to this size have every scenario built at load; larger ones an evenly spaced subset.
_CHECK_ALL = 20_000


def _check_scenarios(study: Study) -> None:
    """Build every scenario once (an evenly spaced subset, first and last included, of a
    study over :data:`_CHECK_ALL`), so a bad combination fails before any run. A study
    over :data:`MAX_SCENARIOS` is refused before its plan is built."""
    n = study.n_scenarios
    if n > MAX_SCENARIOS:
        raise _fail(f"the study has {n:.3g} scenarios, more than the {MAX_SCENARIOS:.0e} a study may "
                    "hold; use fewer grid values or samples, or split it into several studies")
    plan = study.plan()
    cols = plan.columns
    rows = range(plan.n) if plan.n <= _CHECK_ALL else np.unique(
        np.linspace(0, plan.n - 1, _CHECK_ALL).round().astype(np.int64))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in rows:
            study.build_scenario({k: v[i] for k, v in cols.items()})


# ---------------------------------------------------------------------------
# writing (reproduction files)
# ---------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ParameterError(f"cannot write non-finite {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ParameterTypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k: str) -> str:
    return k if k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k) else json.dumps(k)


def study_to_toml(config: Mapping) -> str:
    """Render a study mapping (nested tables of scalars and lists) as TOML.

    ``tomllib.loads(study_to_toml(d)) == d`` for the mappings a study holds.
    """
    lines: list[str] = []

    def table(name: str, body: Mapping) -> None:
        scalars = {k: v for k, v in body.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in body.items() if isinstance(v, dict)}
        if scalars or not subs:
            lines.append(f"[{name}]")
            lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
            lines.append("")
        for k, v in subs.items():
            table(f"{name}.{_toml_key(k)}", v)

    for name, body in config.items():
        if not isinstance(body, dict):
            raise ParameterTypeError(f"top-level `{name}` must be a table")
        table(_toml_key(name), body)
    return "\n".join(lines)
