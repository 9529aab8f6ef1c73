"""Replay of a recorded sensor file through a :class:`~.runtime.Runtime`.

The file is CSV with one header row ``time,body_acc,wheel_acc,deflection``;
header cells may carry a unit in brackets or parentheses (``body_acc [g]``,
``deflection (mm)``, ``time [ms]``) and values are converted to SI, with the
unit spellings of :data:`mrsuspension.lab.io.UNITS`. Lines starting with ``#``
are comments; comma, semicolon and tab delimiters are recognised. One row per
controller sample: the time step must equal the runtime's sample time. A
sensor cell may read ``nan`` or ``inf`` (a faulty reading: the runtime drops
and counts it); the time column must be finite.

Every problem raises :class:`~mrsuspension.errors.DataFileError` naming the
file, the column and the 1-based line.
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataFileError
from ..records import UNITS

__all__ = ["SENSOR_COLUMNS", "SensorRecord", "read_sensor_csv", "write_sensor_csv", "replay",
           "ReplayResult"]

#: Column -> (SI unit, accepted spellings, lower case).
SENSOR_COLUMNS = {
    "time": ("s", ("time", "t")),
    "body_acc": ("m/s^2", ("body_acc", "body_acceleration", "acc_body", "a_b")),
    "wheel_acc": ("m/s^2", ("wheel_acc", "wheel_acceleration", "acc_wheel", "a_t", "unsprung_acc")),
    "deflection": ("m", ("deflection", "suspension_deflection", "stroke", "suspension_travel")),
}

_HEADER = re.compile(r"^\s*(?P<name>.*?)\s*(?:[\[(](?P<unit>[^\])]*)[\])])?\s*$")


@dataclass(frozen=True)
class SensorRecord:
    """A sensor file in SI units: ``time`` (n,) [s], ``measurements`` (n, 3)
    [m/s^2, m/s^2, m], ``lines`` (n,) file line of each row."""

    time: np.ndarray
    measurements: np.ndarray
    lines: np.ndarray
    source: str


def _canonical(name: str) -> str | None:
    key = name.strip().lower().replace(" ", "_").replace("-", "_")
    for canon, (_, spellings) in SENSOR_COLUMNS.items():
        if key in spellings:
            return canon
    return None


def read_sensor_csv(path: str | Path, *, sample_time: float | None = None) -> SensorRecord:
    """Read and check a sensor CSV file.

    Parameters
    ----------
    path : str or Path
    sample_time : float, optional
        When given, every time step must equal it (to 1e-6 relative).

    Raises
    ------
    FileNotFoundError, DataFileError
    """
    from .._files import require_file
    path = require_file(path, "sensor file")
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{src}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    body = [(i, line) for i, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.strip().startswith("#")]
    if not body:
        raise DataFileError(f"{src}: no header row found (the file is empty or only comments)")
    head_no, head = body[0]
    delimiter = max((",", ";", "\t"), key=head.count)
    cells = next(csv.reader([head], delimiter=delimiter))
    where, factor = {}, {}
    for idx, cell in enumerate(cells):
        m = _HEADER.match(cell)
        name, unit = (m.group("name"), m.group("unit")) if m else (cell, None)
        canon = _canonical(name)
        if canon is None:
            continue
        if canon in where:
            raise DataFileError(f"{src}: columns {cells[where[canon]]!r} and {cell!r} both look like "
                                f"{canon!r}; rename one")
        si = SENSOR_COLUMNS[canon][0]
        if unit is None or not unit.strip():
            f = 1.0
        else:
            key = unit.strip().lower().replace(" ", "")
            if key not in UNITS[si]:
                raise DataFileError(f"{src}: column {cell!r} has unit {unit!r}, which is not a unit of "
                                    f"{canon} (accepted: {', '.join(sorted(UNITS[si]))})")
            f = UNITS[si][key]
        where[canon], factor[canon] = idx, f
    missing = [c for c in SENSOR_COLUMNS if c not in where]
    if missing:
        raise DataFileError(f"{src}: missing column(s) {missing}; the header (line {head_no}) has {cells}; "
                            "expected time,body_acc,wheel_acc,deflection")
    rows = body[1:]
    if not rows:
        raise DataFileError(f"{src}: no data rows after the header")
    n = len(rows)
    data = {c: np.empty(n) for c in SENSOR_COLUMNS}
    lines = np.empty(n, dtype=int)
    for k, cells_k in enumerate(csv.reader((r[1] for r in rows), delimiter=delimiter)):
        line_no = rows[k][0]
        lines[k] = line_no
        for canon, idx in where.items():
            header = cells[idx]
            if idx >= len(cells_k):
                raise DataFileError(f"{src}: line {line_no}, column {header!r}: missing cell "
                                    f"(the row has {len(cells_k)} cell(s))")
            cell = cells_k[idx].strip()
            try:
                v = float(cell)
            except ValueError:
                raise DataFileError(f"{src}: line {line_no}, column {header!r}: {cell!r} is not a number") from None
            if canon == "time" and not math.isfinite(v):
                raise DataFileError(f"{src}: line {line_no}, column {header!r}: time is {cell!r}; "
                                    "every row needs a finite time")
            data[canon][k] = v * factor[canon]
    t = data["time"]
    if n > 1:
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataFileError(f"{src}: line {lines[k]}, column {cells[where['time']]!r}: time {t[k]:g} s "
                                f"does not increase (line {lines[k - 1]}: {t[k - 1]:g} s)")
        if sample_time is not None:
            off = np.flatnonzero(np.abs(dt - sample_time) > 1e-6 * sample_time + 1e-12)
            if off.size:
                k = int(off[0]) + 1
                raise DataFileError(
                    f"{src}: line {lines[k]}, column {cells[where['time']]!r}: time step {dt[k - 1]:g} s "
                    f"differs from the controller sample time {sample_time:g} s; resample the file "
                    "to one row per controller sample")
    meas = np.column_stack([data["body_acc"], data["wheel_acc"], data["deflection"]])
    return SensorRecord(time=t, measurements=meas, lines=lines, source=src)


def write_sensor_csv(path: str | Path, time, measurements, *, comments=()) -> Path:
    """Write ``time [s],body_acc [m/s^2],wheel_acc [m/s^2],deflection [m]`` rows
    (17 significant digits, so a replay reads back the same numbers)."""
    path = Path(path)
    t = np.asarray(time, dtype=float)
    m = np.asarray(measurements, dtype=float)
    if m.shape != (t.size, 3):
        raise ValueError(f"`measurements` must have shape ({t.size}, 3) (got {m.shape})")
    with path.open("w", encoding="utf-8", newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write("time [s],body_acc [m/s^2],wheel_acc [m/s^2],deflection [m]\n")
        for ti, row in zip(t.tolist(), m.tolist()):
            fh.write(f"{ti!r},{row[0]!r},{row[1]!r},{row[2]!r}\n")
    return path


@dataclass(frozen=True)
class ReplayResult:
    """Currents of a replay: ``time`` (n,) [s], ``current`` (n,) [A], ``mode``
    (n,) (0 normal, 1 fallback), status, and the runtime's fault counters at
    the end (``faults``, :meth:`~.runtime.Runtime.status`)."""

    time: np.ndarray
    current: np.ndarray
    success: bool
    status: str
    message: str
    source: str
    max_current: float = float("nan")
    mode: np.ndarray | None = None
    faults: dict | None = None

    def mode_spans(self) -> list:
        """[(start [s], end [s]) of each fallback span]."""
        if self.mode is None or not self.mode.size:
            return []
        m = np.concatenate([[0], self.mode.astype(int), [0]])
        on, off = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
        dt = float(self.time[1] - self.time[0]) if self.time.size > 1 else 0.0
        return [(float(self.time[a]), float(self.time[b - 1]) + dt) for a, b in zip(on, off)]

    def summary(self) -> dict:
        c = self.current
        return {"rows": int(c.size), "source": self.source, "status": self.status, "message": self.message,
                "faults": self.faults, "fallback_spans_s": [list(s) for s in self.mode_spans()],
                "duration_s": float(self.time[-1] - self.time[0]) if c.size else 0.0,
                "current_mean_A": float(np.mean(c)) if c.size else None,
                "current_rms_A": float(np.sqrt(np.mean(c * c))) if c.size else None,
                "current_max_A": float(np.max(c)) if c.size else None,
                "time_at_max_current_fraction": float(np.mean(c >= self.max_current - 1e-12)) if c.size else None}


def replay(path: str | Path, runtime) -> ReplayResult:
    """Feed every row of a sensor file to ``runtime.step``; one current per row.

    The runtime is reset first. A non-finite current stops the replay with
    status "failed" and says at which line.
    """
    rec = read_sensor_csv(path, sample_time=runtime.sample_time)
    runtime.reset()
    out = np.empty(rec.time.size)
    mode = np.zeros(rec.time.size, dtype=np.int8)
    for i in range(rec.time.size):
        # A nan/inf reading is a fault the step drops and counts (its test `y - y != 0` is
        # nan for them): no numpy warning per faulty cell on the Python backend.
        with np.errstate(invalid="ignore", over="ignore"):
            c = runtime.step(rec.measurements[i])
        mode[i] = runtime.mode
        if not math.isfinite(c):
            return ReplayResult(rec.time[:i], out[:i], False, "failed",
                                f"non-finite current at line {rec.lines[i]} (t = {rec.time[i]:g} s)", rec.source,
                                runtime.damper.max_current, mode[:i], runtime.status())
        out[i] = c
    return ReplayResult(rec.time, out, True, "ok", f"{out.size} rows replayed", rec.source,
                        runtime.damper.max_current, mode, runtime.status())
