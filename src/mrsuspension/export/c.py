"""Write a runtime (controller + observer + actuator model) as C99.

``mrs_controller.h`` declares a fixed-size state struct and

* ``void mrs_init(mrs_state *s)`` -- the initial state (gains, model constants,
  zero estimate, empty rings);
* ``double mrs_step(mrs_state *s, const double meas[3])`` -- one controller
  sample: meas = {body acceleration [m/s^2], wheel acceleration [m/s^2],
  suspension deflection [m]}, returns the coil current [A]; any reading may be
  NaN, infinite or out of range (it is dropped and counted);
* ``void mrs_status(const mrs_state *s, mrs_status_t *out)`` -- the mode
  (0 normal, 1 fallback), the faults flagged at the last sample and the fault
  counters (:data:`mrsuspension.estimation.health.STATUS_FIELDS`, the fields
  :meth:`mrsuspension.runtime.Runtime.status` names).

``mrs_controller.c`` holds the translation (:mod:`.translate`) of the runtime's
step function -- :func:`mrsuspension.runtime.runtime.runtime_step` with the
controller's law, the damper model, the lag and the Kalman observer it calls --
and the initial arrays as literals (17 significant digits, so they read back
bit for bit), each with a comment saying where it comes from. Nothing is
allocated; the only C library functions called are ``tanh``, ``exp``,
``fabs`` and ``ldexp`` (the exact power of two of the package's tanh).
"""
from __future__ import annotations

from .._files import write_text as _write_text

import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control import laws
from ..control.predict import PRED_LAYOUT
from ..control.preview import PREVIEW_AT, load_window
from ..damper import DAMPER_FIELDS
from ..errors import ParameterError
from ..estimation import health
from ..params import SigmoidDamper
from ..estimation import observer as ob
from ..sensing.kalman import STATE_NAMES
from .translate import C_HELPERS, LIBM_ALLOWED, Translator

__all__ = ["generate_c", "export_c", "ExportResult", "C_NAME", "H_NAME"]

C_NAME = "mrs_controller.c"
H_NAME = "mrs_controller.h"

_HDR_LABELS = ("law outputs a current (1) or a force (0)", "controllable damper present",
               "assumed actuator delay [samples]", "command ring length", "law-output ring length",
               "law window [samples]", "lag gain per sample, rising", "lag gain per sample, falling",
               "command ring offset in rs", "law-output ring offset in rs")


def _fmt(v: float) -> str:
    s = repr(float(v))
    if "." not in s and "e" not in s and "inf" not in s and "nan" not in s:
        s += ".0"
    if not np.isfinite(v):
        raise ParameterError(f"cannot export a non-finite constant ({v!r})")
    return s


def _op_labels() -> list[str]:
    lab = [""] * ob.OP_LEN
    for i in range(ob.NX):
        for k in range(ob.NX):
            lab[ob.O_PHI + ob.NX * i + k] = f"Phi[{i}][{k}]"
        lab[ob.O_GAMMA + i] = f"Gamma[{i}]"
        for m in range(ob.NY):
            lab[ob.O_K + ob.NY * i + m] = f"K[{i}][{m}]"
    for m in range(ob.NY):
        for k in range(ob.NX):
            lab[ob.O_C + ob.NX * m + k] = f"C[{m}][{k}]"
        lab[ob.O_D + m] = f"D[{m}]"
    return lab


def _fp_labels() -> list[str]:
    lab = [""] * health.FP_LEN
    for name in ("G_TV", "G_HOLD", "G_RECOVER", "G_NSIG", "G_MSAMP", "G_FALLBACK", "G_FCURRENT"):
        lab[getattr(health, name)] = name[2:].lower()
    for i in range(4):
        lab[health.G_SKY + i] = f"skyhook gain[{i}]"
    for c, ch in enumerate(("body_acc", "wheel_acc", "deflection")):
        for name in ("L_LO", "L_HI", "L_RATE", "L_STUCK", "L_TOL", "L_SIGMA"):
            lab[health.G_CH0 + health.GC_STRIDE * c + getattr(health, name)] = f"{ch} {name[2:].lower()}"
    for m in range(8):
        for i in range(ob.NX):
            for c in range(ob.NY):
                lab[health.G_GAINS + ob.NX * ob.NY * m + ob.NY * i + c] = f"K(mask {m})[{i}][{c}]"
    for i in range(ob.NX):
        for c in range(ob.NY):
            lab[health.G_RESET + ob.NY * i + c] = f"reset[{i}][{c}]"
        for k in range(ob.NX):
            lab[health.G_PPOST + ob.NX * i + k] = f"P_post[{i}][{k}]"
    return lab


def _law_labels(kind: int, n: int) -> list[str]:
    lab = [f"p[{i}]" for i in range(n)]
    if kind == laws.KIND_SMC:
        starts = sorted(laws.SMC_LAYOUT.items(), key=lambda kv: kv[1])
        for (name, off), nxt in zip(starts, starts[1:] + [("end", n)]):
            for i in range(off, min(nxt[1], n)):
                lab[i] = name if nxt[1] - off == 1 else f"{name}[{i - off}]"
    return lab


def _limits(sensors) -> str:
    return "; ".join(f"{n} ({s.range_min:g}, {s.range_max:g}), rate {s.rate_limit:g}/s, stuck {s.stuck_time:g} s"
                     for n, s in zip(("body_acc", "wheel_acc", "deflection"), sensors.channels))


def _health_text(h) -> str:
    fb = (f"fallback skyhook {h.sky_damping:g} N s/m" if h.fallback == "skyhook" else
          f"fallback fixed {h.fallback_current:g} A ({h.fallback_source.replace('*/', '* /')})")
    return (f"innovation bound {h.innovation_sigma:g} sigma for {h.innovation_samples} samples, hold "
            f"{h.hold_time:g} s, back to normal after {h.recovery_samples} good samples, {fb}")


def _array(name: str, values, labels, comment: str) -> str:
    values = np.asarray(values, dtype=float)
    lines = [f"/* {line} */" for line in comment.splitlines()]
    lines.append(f"static const double {name}[{values.size}] = {{")
    for i, v in enumerate(values):
        lab = labels[i] if labels and i < len(labels) and labels[i] else f"[{i}]"
        lines.append(f"    {_fmt(v)},  /* {i}: {lab} */")
    lines.append("};")
    return "\n".join(lines)


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote."""

    c_path: Path
    h_path: Path
    functions: tuple
    state_doubles: int
    libm_calls: tuple

    def summary(self) -> dict:
        return {"c_file": str(self.c_path), "h_file": str(self.h_path), "functions": list(self.functions),
                "state_doubles": self.state_doubles, "state_bytes": 8 * self.state_doubles,
                "libm_calls": list(self.libm_calls)}


def _what_is_exported(runtime) -> str:
    """Header lines naming the delay, layout, damper, vehicle and gains the C was built for."""
    act, veh, d = runtime.actuator, runtime.vehicle, runtime.damper
    layout = getattr(runtime, "passive_damping", True)
    lines = [f"Delay the controller assumes: {1000 * act.delay:g} ms ({act.reading} reading), current lag "
             f"rise/fall {act.rise_time_constant:g}/{act.fall_time_constant:g} s.",
             "Layout: " + ("parallel (MR damper beside c_s, Eq. 3)" if layout else "replace (MR damper replacing c_s)")
             + ".",
             "Damper (Eq. 1-2" + (", Table 3" if d == SigmoidDamper() else ", from a damper file")
             + "): " + ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in d.to_dict().items())
             + ".",
             f"Vehicle: m_b {veh.sprung_mass:g} kg, m_t {veh.unsprung_mass:g} kg, k_b {veh.spring_stiffness:g} N/m, "
             f"k_t {veh.tire_stiffness:g} N/m, c_s {veh.passive_damping:g} N s/m.",
             "Gains and parameters: " + ", ".join(f"{k} {v}" for k, v in runtime.controller.describe().items()
                                                  if k != "name" and v is not None) + "."]
    if runtime.packed.kind == laws.KIND_PREDICTIVE:
        g = runtime.packed.params[PRED_LAYOUT["g"]:PRED_LAYOUT["g"] + 4]
        lines.append("State-feedback gain of the predicted-state law (force = g . x^, x^ = [z_b, z_b - z_t, dz_b, "
                     "dz_b - dz_t]): " + ", ".join(f"{v:.6g}" for v in g) + ".")
    return "".join(textwrap.fill(line, 110, subsequent_indent="   ") + "\n" for line in lines)


def generate_c(runtime) -> tuple[str, str, dict]:
    """C source, header text and facts (functions, state size) for ``runtime``.

    Raises
    ------
    TranslationError
        If the law (or anything it calls) uses Python outside the subset.
    """
    lay = runtime.layout()
    tv = runtime.time_varying
    tr = Translator()
    kinds = ["array"] * (12 if tv else 10)
    entry = tr.entry(runtime.source_function, kinds)
    n_prev = int(getattr(runtime, "preview_points", 0))
    window_entry = (tr.entry(load_window, ["array", ("const", PREVIEW_AT), ("const", n_prev), "array", "array"])
                    if n_prev else None)
    fields = [("hdr", lay.hdr), ("op", lay.op), ("os", lay.os), ("p", lay.p), ("cs", lay.cs), ("pd", lay.pd),
              ("rs", lay.rs), ("fp", lay.fp), ("fs", lay.fs)]
    if tv:
        fields += [("cov", lay.cov), ("cq", lay.cq)]
    ctrl = runtime.controller.describe()
    design = runtime.design
    st = runtime.observer
    veh = runtime.vehicle
    comments = {
        "hdr": "Runtime settings (mrsuspension.runtime.runtime H_* layout): from Controller.pack and the\n"
               f"actuator the controller assumes: delay {runtime.actuator.delay:g} s, rise/fall time constants "
               f"{runtime.actuator.rise_time_constant:g}/{runtime.actuator.fall_time_constant:g} s.",
        "op": "Kalman observer (mrsuspension.estimation.observer O_* layout), sample time "
              f"{design.sample_time:g} s: Phi = expm(A T), Gamma = ZOH input of the augmented Eq. 4 model\n"
              f"(states {', '.join(STATE_NAMES)}), C/D the sensor rows, K the "
              + ("initial steady-state gain (overwritten by the Riccati recursion)" if tv else
                 "steady-state gain P C' (C P C' + R)^-1 from scipy.linalg.solve_discrete_are")
              + f";\nroad model ISO 8608 class {st.road_class} at {st.speed:g} m/s, force_noise {st.force_noise:g} N, "
              f"bias_walk {st.bias_walk:g} (m/s^2)/sqrt(s);\n"
              f"car: m_b {veh.sprung_mass:g} kg, m_t {veh.unsprung_mass:g} kg, k_b {veh.spring_stiffness:g} N/m, "
              f"k_t {veh.tire_stiffness:g} N/m, c_s {veh.passive_damping:g} N s/m (Table 3 unless changed).",
        "os": "Initial observer estimate (zero) and scratch.",
        "p": f"Law parameters from {type(runtime.controller).__name__}.pack (kind {runtime.packed.kind}): "
             f"{ctrl}",
        "cs": "Initial law state (zero).",
        "pd": "Sigmoid damper, Eq. 1-2 (Table 3 unless a damper file was given), DAMPER_FIELDS order, as the\n"
              "simulator uses it (SigmoidDamper.plant_array: f0 per the damper's offset reading).",
        "rs": "Counters and rings (RS_* layout), initially zero.",
        "fp": "Plausibility, observer-health and fallback settings (mrsuspension.estimation.health G_* layout):\n"
              "per channel range, rate limit, stuck samples and tolerance, steady innovation std; the Kalman\n"
              "gains of the 8 sets of channels in use; the reset map; the steady posterior covariance.\n"
              f"Limits: {_limits(runtime.sensors)}; health: {_health_text(runtime.sensors.health)}.",
        "fs": "Mode, fault counters and per-channel check state (S_* / K_* layout), initially zero.",
        "cov": "Initial covariance P0 = diag(initial_std^2) and scratch (C_* layout).",
        "cq": "Process noise Q (Van Loan discretisation) and the diagonal of R (sensor noise^2).",
    }
    labels = {"hdr": list(_HDR_LABELS), "op": _op_labels(), "pd": list(DAMPER_FIELDS), "fp": _fp_labels(),
              "p": _law_labels(runtime.packed.kind, lay.p.size)}
    body = tr.source()
    libm = sorted(set(re.findall(r"\b(tanh|exp|fabs|ldexp|sqrt|pow|log|sin|cos|floor|ceil|fmod|fmin|fmax)\s*\(", body)))
    bad = [f for f in libm if f not in LIBM_ALLOWED]
    if bad:
        raise ParameterError(f"generated C calls {bad}, outside tanh/exp/fabs/ldexp; the translator is at fault")
    ctrl_name = runtime.controller.name
    banner = (f"Generated by mrsuspension: controller {ctrl_name!s}, Kalman observer "
              f"({'time-varying' if tv else 'steady-state'} gain), sample time {runtime.sample_time:g} s.\n"
              + _what_is_exported(runtime) +
              "Translated from the Python source the simulator and the runtime run; do not edit by hand.")
    status_struct = "\n".join(f"    long {name};" for name, _ in health.STATUS_FIELDS)
    status_copy = "\n".join(f"    out->{name} = (long)s->fs[{i}];" for name, i in health.STATUS_FIELDS)
    struct = "\n".join(f"    double {n}[{np.asarray(v).size}];" for n, v in fields)
    n_doubles = int(sum(np.asarray(v).size for _, v in fields))
    preview_decl = preview_def = ""
    if window_entry is not None:
        preview_decl = f"""
/* The preview window for the next mrs_step: heights [m] of the road the wheel meets now
   and at each of the next {n_prev - 1} samples, and 1 where a height is a fresh scan, 0 where
   it is held. A non-finite height is held from the point before it and flagged. The window
   stays until the next call; before the first, the law runs without preview. */
#define MRS_PREVIEW_POINTS {n_prev}
void mrs_set_preview(mrs_state *s, const double heights[MRS_PREVIEW_POINTS],
                     const double fresh[MRS_PREVIEW_POINTS]);
"""
        preview_def = f"""
void mrs_set_preview(mrs_state *s, const double heights[MRS_PREVIEW_POINTS],
                     const double fresh[MRS_PREVIEW_POINTS])
{{
    double h[MRS_PREVIEW_POINTS];
    double f[MRS_PREVIEW_POINTS];
    int i;
    for (i = 0; i < MRS_PREVIEW_POINTS; ++i) {{
        h[i] = heights[i];
        f[i] = fresh[i];
    }}
    {window_entry.name}(s->cs, h, f);
}}
"""
    header = f"""/* {banner} */
#ifndef MRS_CONTROLLER_H
#define MRS_CONTROLLER_H

#ifdef __cplusplus
extern "C" {{
#endif

/* Fixed-size state: {n_doubles} doubles ({8 * n_doubles} bytes); no allocation anywhere. */
typedef struct {{
{struct}
}} mrs_state;

/* Load gains, model constants and the zero initial state. */
void mrs_init(mrs_state *s);

/* One controller sample. meas = {{body acceleration [m/s^2], wheel acceleration [m/s^2],
   suspension deflection [m]}}; returns the coil current [A]. A NaN, infinite, out-of-range,
   too fast or stuck reading is dropped (the observer runs on the other channels) and counted. */
double mrs_step(mrs_state *s, const double meas[3]);
{preview_decl}
/* Mode and fault counters after the last mrs_step. mode: 0 normal, 1 fallback law.
   fault_flags: sum over channels c (0 body_acc, 1 wheel_acc, 2 deflection) of
   4^c (stuck) + 2 * 4^c (missing: unused longer than the hold time), at the last sample.
   <channel>_nonfinite/_out_of_range/_rate/_stuck: readings dropped for that cause;
   <channel>_missing: times the channel went missing; observer_resets: resets of the
   estimate (non-finite, or innovations beyond the bound); fallback_entries/_samples. */
typedef struct {{
{status_struct}
}} mrs_status_t;

void mrs_status(const mrs_state *s, mrs_status_t *out);

#ifdef __cplusplus
}}
#endif
#endif
"""
    arrays = "\n\n".join(_array(f"mrs_init_{n}", v, labels.get(n), comments[n]) for n, v in fields)
    copies = "\n".join(f"    for (i = 0; i < {np.asarray(v).size}; ++i) s->{n}[i] = mrs_init_{n}[i];"
                       for n, v in fields)
    call_args = ", ".join(f"s->{n}" if n != "meas" else "m" for n in
                          ["hdr", "op", "os", "p", "cs", "pd", "rs", "meas", "fp", "fs"]
                          + (["cov", "cq"] if tv else []))
    source = f"""/* {banner} */
#include <math.h>
#include "{H_NAME}"

{C_HELPERS}
{arrays}

{body}
void mrs_init(mrs_state *s)
{{
    int i;
{copies}
}}

double mrs_step(mrs_state *s, const double meas[3])
{{
    double m[3];
    m[0] = meas[0];
    m[1] = meas[1];
    m[2] = meas[2];
    return {entry.name}({call_args});
}}
{preview_def}
void mrs_status(const mrs_state *s, mrs_status_t *out)
{{
{status_copy}
}}
"""
    facts = {"functions": tuple(f.name for f in tr._order), "state_doubles": n_doubles,
             "libm_calls": tuple(libm)}
    return source, header, facts


def export_c(runtime, out_dir: str | Path) -> ExportResult:
    """Write ``mrs_controller.c`` and ``mrs_controller.h`` for ``runtime`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    source, header, facts = generate_c(runtime)
    c_path, h_path = out / C_NAME, out / H_NAME
    _write_text(c_path, source, encoding="utf-8")
    _write_text(h_path, header, encoding="utf-8")
    return ExportResult(c_path, h_path, facts["functions"], facts["state_doubles"], facts["libm_calls"])
