"""Reading lab records (CSV) and damper files (JSON / TOML).

A lab record is a CSV file with one header row and one sample per row. Header
cells name a quantity and may carry a unit in brackets or parentheses,
``force [kN]``, ``time (ms)``, or as a suffix in the package's own key style,
``time_s``, ``delay_ms``, ``body_acc_m_s2`` (``_`` between the parts of a unit
reads as ``/``); values are converted to SI on reading. Lines that
start with ``#`` are comments (free-form metadata). Comma, semicolon and tab
delimiters are recognised.

Every problem with a file raises :class:`~mrsuspension.errors.DataFileError`
(a ``ValueError``) whose message names the file, the column and, where it
applies, the 1-based line number in the file -- never a traceback from deep
inside numpy.

Canonical quantity names (and the header spellings recognised for them) are in
:data:`QUANTITIES`. Other header names are mapped with ``column_map``,
``{"force": "Kraft"}``; units missing from the header can be given with
``units``, ``{"force": "kN"}``.
"""
from __future__ import annotations

import csv
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from ._jsonutil import dumps
from .errors import DataFileError, ParameterError, ParameterTypeError
from .params import SigmoidDamper

__all__ = ["QUANTITIES", "UNITS", "LabRecord", "read_record", "write_record",
           "parse_assignments", "load_damper", "save_damper"]

#: Canonical quantity -> (SI unit, accepted header spellings, lower case).
QUANTITIES: dict[str, tuple[str, tuple[str, ...]]] = {
    "time": ("s", ("time", "t")),
    "force": ("N", ("force", "f", "damper_force", "damping_force")),
    "current": ("A", ("current", "i", "coil_current", "current_command", "command")),
    "displacement": ("m", ("displacement", "x", "stroke", "position")),
    "velocity": ("m/s", ("velocity", "v", "stroke_rate", "speed")),
    "body_acceleration": ("m/s^2", ("body_acceleration", "body_acc", "acc_body",
                                    "sprung_mass_acceleration", "a_b")),
    "suspension_deflection": ("m", ("suspension_deflection", "deflection",
                                    "suspension_travel", "rattle_space")),
    "tire_load": ("N", ("tire_load", "tyre_load", "tire_dynamic_load",
                        "tyre_dynamic_load", "dynamic_tire_load")),
    "road": ("m", ("road", "z_r", "road_height", "road_displacement", "zr")),
    "wheel_displacement": ("m", ("wheel_displacement", "z_t", "zt", "wheel")),
    "delay": ("s", ("delay", "tau", "actuator_delay")),
}

#: SI unit -> {accepted unit spelling: factor to SI}.
UNITS: dict[str, dict[str, float]] = {
    "s": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0},
    "N": {"n": 1.0, "kn": 1e3, "dan": 10.0, "mn": 1e-3},
    "A": {"a": 1.0, "ma": 1e-3},
    "m": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6},
    "m/s": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "m/s^2": {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "g": 9.80665,
              "mm/s^2": 1e-3, "mm/s2": 1e-3, "cm/s^2": 1e-2},
}

_HEADER = re.compile(r"^\s*(?P<name>.*?)\s*(?:[\[(](?P<unit>[^\])]*)[\])])?\s*$")


@dataclass(frozen=True)
class LabRecord:
    """Columns of a lab CSV file, converted to SI units.

    Attributes
    ----------
    columns : dict of str to ndarray
        Canonical quantity name -> float array (n,), SI units (see :data:`QUANTITIES`).
    source : str
        File the record came from (for messages).
    headers : dict of str to str
        Canonical name -> the header cell it was read from.
    units : dict of str to str
        Canonical name -> the unit the file used (before conversion).
    lines : ndarray of int
        1-based line number in the file of each sample (for messages).
    comments : tuple of str
        The ``#`` comment lines, without the ``#``.
    """

    columns: dict
    source: str
    headers: dict
    units: dict
    lines: np.ndarray
    comments: tuple = field(default_factory=tuple)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(self.lines)

    def line_of(self, index: int) -> int:
        """File line number of sample ``index``."""
        return int(self.lines[index])


def _canonical(header_name: str) -> str | None:
    key = header_name.strip().lower().replace(" ", "_").replace("-", "_")
    for name, (_, spellings) in QUANTITIES.items():
        if key in spellings:
            return name
    return None


def _unit_suffix(header_name: str) -> tuple[str, str] | None:
    """(name, unit) of a header in the unit-suffix style, ``time_s`` -> ("time", "s"),
    ``body_acc_m_s2`` -> ("body_acc", "m/s2"): the longest leading name that is a known
    quantity whose SI dimension has the rest as a unit; None when there is none."""
    parts = header_name.strip().replace("-", "_").split("_")
    for k in range(len(parts) - 1, 0, -1):
        name, unit = "_".join(parts[:k]), "/".join(parts[k:])
        quantity = _canonical(name)
        if quantity is not None and unit.lower() in UNITS[QUANTITIES[quantity][0]]:
            return name, unit
    return None


def _unit_factor(path: str, quantity: str, header: str, unit: str | None) -> tuple[float, str]:
    si, _ = QUANTITIES[quantity]
    if unit is None or unit.strip() == "":
        return 1.0, si
    table = UNITS[si]
    key = unit.strip().lower().replace(" ", "")
    if unit.strip().startswith("M") and key.startswith("m") and key in table and table[key] < 1.0:
        # The spellings are matched without case, so "MN" (mega) would read as mN (milli).
        raise DataFileError(
            f"{path}: column {header!r} has unit {unit!r}: a capital M is mega, which is not accepted, "
            f"and the lower-case spelling {key!r} is milli (x{table[key]:g}); write {key!r} if milli is meant, "
            f"or convert the column")
    if key not in table:
        raise DataFileError(
            f"{path}: column {header!r} has unit {unit!r}, which is not a unit of {quantity} "
            f"(accepted: {', '.join(sorted(table))}); fix the header or pass the unit "
            f"with `units` / --unit {quantity}=UNIT")
    return table[key], unit.strip()


def parse_assignments(items: Iterable[str] | None, what: str) -> dict[str, str]:
    """Parse ``["force=Kraft", "time=t_ms"]`` (CLI ``--column`` / ``--unit``) into a dict."""
    out: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise ParameterError(f"`{what}` entries must look like NAME=VALUE (got {item!r})")
        name = name.strip()
        if name not in QUANTITIES:
            raise ParameterError(f"`{what}` names unknown quantity {name!r}; known: {sorted(QUANTITIES)}")
        out[name] = value.strip()
    return out


def read_record(path: str | Path, *, required: Sequence[str],
                optional: Sequence[str] = (),
                column_map: Mapping[str, str] | None = None,
                units: Mapping[str, str] | None = None,
                min_rows: int = 3, monotonic_time: bool = True) -> LabRecord:
    """Read a lab CSV file into SI arrays, checking it as it goes.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    required : sequence of str
        Canonical quantities (keys of :data:`QUANTITIES`) that must be present.
    optional : sequence of str
        Quantities read when present.
    column_map : mapping, optional
        Canonical name -> header name in the file (without the unit), for files
        whose headers are not among the recognised spellings.
    units : mapping, optional
        Canonical name -> unit, for columns whose header carries no unit (a
        unit in the header wins only if none is given here).
    min_rows : int
        Fewest samples accepted.
    monotonic_time : bool
        Require a strictly increasing ``time`` column.

    Returns
    -------
    LabRecord

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    DataFileError
        Missing or duplicated columns, unknown units, non-numeric cells, NaN or
        infinite values, too few rows, time not strictly increasing. The message
        names the column and the file line.
    """
    path = Path(path)
    src = str(path)
    if path.is_dir():
        raise DataFileError(f"lab file {src!r} is a directory; give a CSV file in it "
                            f"(e.g. {str(path / 'record.csv')!r})")
    if not path.is_file():
        raise FileNotFoundError(f"lab file {src!r} does not exist")
    column_map = dict(column_map or {})
    units = dict(units or {})
    for name in list(required) + list(optional) + list(column_map) + list(units):
        if name not in QUANTITIES:
            raise ParameterError(f"unknown quantity {name!r}; known: {sorted(QUANTITIES)}")

    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataFileError(f"{src}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    raw_lines = text.splitlines()
    comments, body = [], []          # body: (line number, text)
    for number, line in enumerate(raw_lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            comments.append(stripped[1:].strip())
            continue
        body.append((number, line))
    if not body:
        raise DataFileError(f"{src}: no header row found (the file is empty or only comments)")

    header_line_no, header_text = body[0]
    delimiter = max((",", ";", "\t"), key=header_text.count)
    if header_text.count(delimiter) == 0 and len(required) + len(optional) > 1:
        delimiter = ","
    header_cells = next(csv.reader([header_text], delimiter=delimiter))
    parsed = []
    for cell in header_cells:
        m = _HEADER.match(cell)
        name, unit = (m.group("name"), m.group("unit")) if m else (cell.strip(), None)
        if unit is None and _canonical(name) is None:
            name, unit = _unit_suffix(name) or (name, None)
        parsed.append((name, unit))

    # Which file column holds which quantity.
    wanted = list(dict.fromkeys(list(required) + list(optional)))
    mapped_names = {v.strip().lower(): k for k, v in column_map.items()}
    where: dict[str, int] = {}
    for idx, (name, _unit) in enumerate(parsed):
        key = name.strip().lower()
        if key in mapped_names:
            quantity = mapped_names[key]
        else:
            quantity = _canonical(name)
            if quantity in column_map:      # that quantity is mapped to another header
                quantity = None
        if quantity is None or quantity not in wanted:
            continue
        if quantity in where:
            raise DataFileError(
                f"{src}: columns {header_cells[where[quantity]]!r} and {header_cells[idx]!r} "
                f"both look like {quantity!r}; rename one or choose with --column {quantity}=HEADER")
        where[quantity] = idx
    missing = [q for q in required if q not in where]
    if missing:
        hint = "; map other names with --column NAME=HEADER" if not column_map else ""
        for q in missing:
            if q in column_map:
                raise DataFileError(
                    f"{src}: column {column_map[q]!r} (mapped to {q!r}) is not in the header "
                    f"{header_cells}")
        raise DataFileError(
            f"{src}: missing column(s) {missing}; the header has {header_cells} "
            f"(recognised names: "
            + ", ".join(f"{q}: {'/'.join(QUANTITIES[q][1][:3])}" for q in missing)
            + f"; a unit in brackets or as a suffix, 'time [s]' or 'time_s'){hint}")

    factors, file_units = {}, {}
    for quantity, idx in where.items():
        name, unit = parsed[idx]
        unit = units.get(quantity, unit)
        factors[quantity], file_units[quantity] = _unit_factor(src, quantity, header_cells[idx], unit)

    rows = body[1:]
    if len(rows) < min_rows:
        raise DataFileError(f"{src}: only {len(rows)} data row(s); at least {min_rows} are needed")
    n = len(rows)
    data = {q: np.empty(n) for q in where}
    lines = np.empty(n, dtype=int)
    reader = csv.reader((r[1] for r in rows), delimiter=delimiter)
    for k, cells in enumerate(reader):
        line_no = rows[k][0]
        lines[k] = line_no
        for quantity, idx in where.items():
            header = header_cells[idx]
            if idx >= len(cells):
                raise DataFileError(
                    f"{src}: line {line_no} has {len(cells)} cell(s); column {header!r} "
                    f"(number {idx + 1}) is missing")
            cell = cells[idx].strip()
            try:
                value = float(cell)
            except ValueError:
                raise DataFileError(
                    f"{src}: line {line_no}, column {header!r}: {cell!r} is not a number") from None
            if not math.isfinite(value):
                raise DataFileError(
                    f"{src}: line {line_no}, column {header!r}: value is {cell!r}; "
                    "remove or interpolate missing samples before analysis")
            data[quantity][k] = value * factors[quantity]

    if monotonic_time and "time" in data:
        dt = np.diff(data["time"])
        bad = np.flatnonzero(dt <= 0.0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataFileError(
                f"{src}: line {lines[k]}, column {header_cells[where['time']]!r}: time "
                f"{data['time'][k]:g} s does not increase (previous line {lines[k - 1]}: "
                f"{data['time'][k - 1]:g} s); sort the file or drop repeated samples")
    return LabRecord(columns=data, source=src,
                     headers={q: header_cells[i] for q, i in where.items()},
                     units=file_units, lines=lines, comments=tuple(comments))


def write_record(path: str | Path, columns: Mapping[str, np.ndarray], *,
                 comments: Sequence[str] = (), digits: int = 6,
                 formats: Mapping[str, str] | None = None) -> Path:
    """Write SI columns to a CSV file with ``name [unit]`` headers.

    Parameters
    ----------
    path : str or Path
        Output file.
    columns : mapping
        Canonical quantity -> array (n,), SI units.
    comments : sequence of str
        Written first as ``# ...`` lines.
    digits : int
        Significant digits per value.
    formats : mapping, optional
        Quantity -> format spec (e.g. ``".3f"``) overriding ``digits``.
    """
    path = Path(path)
    names = list(columns)
    for name in names:
        if name not in QUANTITIES:
            raise ParameterError(f"unknown quantity {name!r}; known: {sorted(QUANTITIES)}")
    arrays = [np.asarray(columns[n], dtype=float) for n in names]
    n = {a.shape for a in arrays}
    if len(n) != 1 or len(next(iter(n))) != 1:
        raise ParameterError("`columns` must be 1-D arrays of equal length")
    with path.open("w", encoding="utf-8", newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write(",".join(f"{q} [{QUANTITIES[q][0]}]" for q in names) + "\n")
        fmts = [f"{{:{(formats or {}).get(q, f'.{digits}g')}}}" for q in names]
        for row in zip(*arrays):
            fh.write(",".join(fm.format(v) for fm, v in zip(fmts, row)) + "\n")
    return path


# --------------------------------------------------------------------------- damper files

def save_damper(damper: SigmoidDamper, path: str | Path) -> Path:
    """Write a damper configuration that :func:`load_damper` (and
    ``SigmoidDamper.from_dict``) read back.

    The file holds exactly ``damper.to_dict()`` -- the Eq. 1-2 parameters in SI
    units -- as JSON (``.json``) or TOML (``.toml``).
    """
    if not isinstance(damper, SigmoidDamper):
        raise ParameterTypeError(f"`damper` must be a SigmoidDamper (got {type(damper).__name__})")
    path = Path(path)
    data = damper.to_dict()
    suffix = path.suffix.lower()
    if suffix == ".toml":
        text = "# Sigmoid MR damper, Eq. 1-2 (SI units), written by mrsuspension\n" + "".join(
            f"{k} = {v!r}\n" if isinstance(v, str) else f"{k} = {float(v)!r}\n" for k, v in data.items())
    elif suffix == ".json":
        text = dumps(data, indent=2) + "\n"
    else:
        raise ParameterError(f"`path` must end in .json or .toml (got {path.name!r})")
    from ._files import write_text
    write_text(path, text, encoding="utf-8")
    return path


def load_damper(path: str | Path) -> SigmoidDamper:
    """Read a damper configuration (JSON or TOML) into a :class:`SigmoidDamper`.

    The file is a flat mapping of ``SigmoidDamper`` fields (missing fields take
    the Table 3 defaults); a mapping under a top-level ``damper`` key is also
    accepted.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    DataFileError
        If the file is not valid JSON/TOML or holds unknown or invalid fields.
    """
    from ._files import require_file
    path = require_file(path, "damper file")
    from ._files import read_text
    text = read_text(path, "damper file")
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        kind = "TOML" if path.suffix.lower() == ".toml" else "JSON"
        hint = ("" if path.suffix.lower() in (".json", ".toml") else
                f"; a {path.suffix or 'suffix-less'} file is read as JSON: give the .json or .toml "
                "file `damper fit --save` writes")
        raise DataFileError(f"{path}: not a valid {kind} damper file ({exc}){hint}") from None
    if isinstance(data, dict) and isinstance(data.get("damper"), dict):
        data = data["damper"]
    if not isinstance(data, dict):
        raise DataFileError(f"{path}: a damper file must hold a mapping of parameters")
    try:
        return SigmoidDamper.from_dict(data)
    except (TypeError, ValueError) as exc:
        raise DataFileError(f"{path}: {exc}") from None
