"""Argument helpers shared by the subcommands: one number parser, one seed
parser, one output pre-check, one run-size check.

Every check raises :class:`~mrsuspension.errors.ParameterError` naming the
option, before any computation; ``cli.main`` prints it as one line, exit 2.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from .._files import DirectoryLock
from .._jsonutil import dumps
from ..errors import ParameterError

__all__ = ["Parser", "finite_float", "strict_int", "comma_list", "no_repeats", "same_files", "parse_values",
           "parse_seeds", "dump_json",
           "output_dir", "output_file", "plot_file", "plot_suffixes", "add_budget_args",
           "check_run_size", "parse_bytes", "release_outputs", "DEFAULT_MAX_STEPS",
           "DEFAULT_MAX_MEMORY", "record_plan", "RECORD_BUDGET", "simulate_seeds", "say_seeds", "precheck_simulate", "load_stops",
           "warn_numpy_engine", "NUMPY_STEPS_PER_S"]

#: Plant steps (scenarios x steps) a command runs without ``--max-steps``: about a minute
#: of the compiled engine on one core.
DEFAULT_MAX_STEPS = 1e9
#: Bytes a command may allocate for its series without ``--max-memory`` (4 GiB).
DEFAULT_MAX_MEMORY = 4 * 2 ** 30


# ---------------------------------------------------------------- numbers
def finite_float(text) -> float:
    """argparse type of every float option: a finite real number (NaN, inf refused)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r})") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number (got {text!r})")
    return v


def strict_int(text) -> int:
    """argparse type of every int option: an integer written as one (1.5, 1e9 refused)."""
    s = str(text).strip()
    if not re.fullmatch(r"[+-]?\d+", s):
        raise argparse.ArgumentTypeError(f"must be an integer (got {text!r})")
    return int(s)


class Parser(argparse.ArgumentParser):
    """``ArgumentParser`` whose ``type=float`` is :func:`finite_float`, ``type=int``
    is :func:`strict_int`, and whose errors are one line (exit 2)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.register("type", float, finite_float)
        self.register("type", int, strict_int)

    def error(self, message):  # noqa: D102 - argparse API
        print(f"{self.prog}: error: {' '.join(str(message).split())} (see {self.prog} --help)",
              file=sys.stderr)
        raise SystemExit(2)

#: Samples (scenarios x recorded times) the CLI keeps by default: about 350 MB of series.
RECORD_BUDGET = 4e6


def comma_list(text, option: str, unique: bool = False) -> list[str]:
    """The stripped entries of a comma list option; a trailing comma is allowed ("100,"),
    an empty entry elsewhere ("100,,101", ",100": a value lost, e.g. an empty shell variable)
    raises ParameterError naming ``option``; with ``unique`` so does an entry listed twice
    (:func:`no_repeats`)."""
    s = str(text).strip()
    parts = [p.strip() for p in (s[:-1] if s.endswith(",") else s).split(",")]
    if len(parts) > 1 and not all(parts):
        raise ParameterError(f"`{option}` has an empty entry (got {text!r}); remove the extra comma or "
                             "fill in the missing value")
    out = [p for p in parts if p]
    return no_repeats(out, option) if unique else out


def no_repeats(items, option: str) -> list:
    """``items``, or ParameterError naming ``option`` when one is listed twice (the same
    scenario run twice: twice the work for a duplicated row)."""
    items = list(items)
    seen = set()
    for x in items:
        if x in seen:
            raise ParameterError(f"`{option}` lists {x!r} twice; give each once")
        seen.add(x)
    return items


def same_files(paths, option: str) -> None:
    """ParameterError naming ``option`` when two of ``paths`` are one file (its data read twice)."""
    paths = [Path(p) for p in paths]
    for i, p in enumerate(paths):
        for q in paths[:i]:
            if p.exists() and q.exists() and os.path.samefile(p, q):
                raise ParameterError(f"`{option}`: {str(p)!r} and {str(q)!r} are the same file; give it once")


def parse_values(text: str, name: str) -> list[float]:
    """Parse ``"28"``, ``"0,5,28"`` or an inclusive range ``"0:45:5"`` into floats.

    Raises ValueError naming the option ``name`` on anything else.
    """
    text = str(text).strip()
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            lo, hi, step = parts
            if not all(math.isfinite(v) for v in parts) or step <= 0 or hi < lo:
                raise ValueError
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            if n > 100_000:
                raise ParameterError(f"`{name}` {text!r} has {n} values (at most 100000); "
                                     "use a coarser step")
            values = [lo + i * step for i in range(n)]
        else:
            values = [float(p) for p in comma_list(text, name)]
    except ValueError as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"`{name}` must be a number, a comma list or an inclusive range "
                             f"start:stop:step with step > 0 (got {text!r})") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"`{name}` must contain finite numbers (got {text!r})")
    return values


#: Largest number of seeds one command runs.
MAX_SEEDS = 100_000


def parse_seeds(text, option: str = "--seeds", *, count: bool = True) -> list[int]:
    """The seeds of ``--seeds LIST|N`` (``count``: a single N means seeds 0..N-1) or of
    ``--seed N`` (``count=False``: one seed, N itself).

    Integers only (``1.5``, ``1e9`` and empty entries are refused), non-negative,
    at most :data:`MAX_SEEDS`; ranges ``a:b[:step]`` are inclusive.
    """
    s = str(text).strip()
    bad = ParameterError(f"`{option}` must be " + (
        "a count N (seeds 0..N-1), a comma list of seeds a,b,c or an inclusive range a:b[:step]"
        if count else "one non-negative integer seed") + f" (got {text!r})")
    if not count:
        if not re.fullmatch(r"\d+", s):
            raise bad
        return [_below_limit(int(s), option)]
    if re.fullmatch(r"\d+", s):
        n = int(s)
        if n < 1:
            raise ParameterError(f"`{option}` count must be at least 1 (got {text!r}); "
                                 "give a list, e.g. --seeds 0, for seed 0")
        if n > MAX_SEEDS:
            raise ParameterError(f"`{option}` {n} seeds is more than {MAX_SEEDS}; run fewer")
        return list(range(n))
    m = re.fullmatch(r"(\d+):(\d+)(?::(\d+))?", s)
    if m:
        lo, hi, step = int(m[1]), int(m[2]), int(m[3] or 1)
        if step < 1 or hi < lo:
            raise bad
        if (hi - lo) // step + 1 > MAX_SEEDS:
            raise ParameterError(f"`{option}` {text!r} is more than {MAX_SEEDS} seeds; run fewer")
        _below_limit(hi, option)
        return list(range(lo, hi + 1, step))
    parts = comma_list(s, option)      # "100," is the list [100]; "100,,101" is refused
    if not parts or not all(re.fullmatch(r"\d+", p) for p in parts):
        raise bad
    if len(parts) > MAX_SEEDS:
        raise ParameterError(f"`{option}` lists more than {MAX_SEEDS} seeds; run fewer")
    return no_repeats([_below_limit(int(p), option) for p in parts], option)


def _below_limit(seed: int, option: str) -> int:
    """``seed``, or ParameterError naming ``option`` when the 64-bit road generator would alias it."""
    from ..roads import SEED_LIMIT
    if seed >= SEED_LIMIT:
        raise ParameterError(f"`{option}` seed {seed} is not below 2**64: the road generator is 64-bit and "
                             f"would repeat seed {seed % SEED_LIMIT}'s road; give a smaller seed")
    return seed


def dump_json(obj, **kw) -> str:
    """JSON with numpy types converted and non-finite floats as null."""
    return dumps(obj, **kw)


# ---------------------------------------------------------------- output paths
_CREATED: list[Path] = []          # folders the pre-checks created (removed again on a refusal)
_LOCKS: list[DirectoryLock] = []   # locks held by this command


def _refuse(option: str, path, why: str) -> ParameterError:
    return ParameterError(f"`{option}` {str(path)!r}: {why}; choose another path")


def _try_directory(d: Path, option: str, shown) -> None:
    """Create ``d`` (and its parents) and create and remove a probe file in it."""
    missing = []
    q = d
    while not q.exists() and q.parent != q:
        missing.append(q)
        q = q.parent
    try:
        d.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise _refuse(option, shown, f"{str(d)!r} is a file, not a directory") from None
    except NotADirectoryError:
        raise _refuse(option, shown, "a part of it is a file, not a directory") from None
    except OSError as exc:
        raise _refuse(option, shown, f"cannot create directory {str(exc.filename or d)!r} "
                                     f"({exc.strerror or exc})") from None
    _CREATED.extend(reversed(missing))
    if not d.is_dir():
        raise _refuse(option, shown, f"{str(d)!r} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".mrsuspension-probe-", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise _refuse(option, shown, f"cannot write in directory {str(d)!r} "
                                     f"({exc.strerror or exc})") from None


def output_dir(path, option: str, *, lock: bool = False) -> Path | None:
    """Check an output directory option before any computation, by trying.

    The directory is created (with its parents) and a probe file created and
    removed in it (``os.access`` says yes to root, so it is not asked). An
    existing file, a parent that is a file, or a folder that cannot be written
    raises :class:`~mrsuspension.errors.ParameterError` naming ``option``.
    ``lock``: also hold ``DIR/.mrsuspension.lock`` for the rest of the command;
    another live run holding it is refused in one line.
    """
    if path is None:
        return None
    if not str(path).strip():
        raise ParameterError(f"`{option}` is empty; give a directory, e.g. {option} runs/out")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(f"`{option}` {str(p)!r} is an existing file; it must be a directory "
                             "(give a new or existing directory)")
    _try_directory(p, option, p)
    if lock:
        lk = DirectoryLock(p)
        try:
            ok = lk.acquire()
        except OSError as exc:
            raise _refuse(option, p, f"cannot create its lock file ({exc.strerror or exc})") from None
        if not ok:
            raise ParameterError(lk.refusal(option))
        _LOCKS.append(lk)
    return p


def output_file(path, option: str, suffixes: tuple[str, ...] = (), inputs=()) -> Path | None:
    """Check an output file option before any computation, by trying.

    A directory, a suffix not in ``suffixes`` (when given), one of the command's
    ``inputs`` (writing would replace it), a parent that is a file or cannot be
    written, or an existing file that cannot be opened for writing raises
    :class:`~mrsuspension.errors.ParameterError` naming ``option``.
    The parent folder is created; an existing file is left as it is.
    """
    if path is None:
        return None
    if not str(path).strip():
        raise ParameterError(f"`{option}` is empty; give a file name")
    p = Path(path)
    for q in inputs:
        if q is not None and p.exists() and Path(q).exists() and os.path.samefile(p, q):
            raise ParameterError(f"`{option}` {str(p)!r} is the input file {str(q)!r}: writing it would "
                                 "replace the input; give another file name")
    if p.is_dir() or str(path).endswith(("/", os.sep)):
        raise ParameterError(f"`{option}` {str(p)!r} is a directory; give a file name "
                             f"(e.g. {str(p / ('out' + (suffixes[0] if suffixes else '')))!r})")
    if suffixes and p.suffix.lower() not in suffixes:
        raise ParameterError(f"`{option}` must end in {' or '.join(suffixes)} (got {str(p)!r})")
    _try_directory(p.parent if str(p.parent) else Path("."), option, p)
    if p.exists():
        try:
            with open(p, "ab"):
                pass
        except OSError as exc:
            raise _refuse(option, p, f"cannot be written ({exc.strerror or exc})") from None
    return p


def record_plan(option: str, n_scenarios: int, t_end: float, dt: float) -> tuple[bool, int]:
    """(record, record_every) for ``--record-every``: an integer, or 'auto' (see the option's help)."""
    if str(option) != "auto":
        try:
            every = int(option)
        except ValueError:
            every = 0
        if every < 1:
            raise ParameterError(f"`--record-every` must be a positive integer or 'auto' (got {option!r})")
        steps = int(round(t_end / dt)) if dt > 0 else 0
        if every > max(1, steps):
            raise ParameterError(f"`--record-every` {every} is more than the run's {steps} plant steps "
                                 f"(--t-end / --dt), so only t = 0 would be kept; give at most {steps}")
        return True, every
    steps = max(1.0, t_end / dt) if dt > 0 else 1.0
    every = max(1, int(np.ceil(n_scenarios * steps / RECORD_BUDGET)))
    if every > 1 and every * dt > 1e-3 + 1e-12:  # decimate never below 1 kHz; dt itself may be coarser
        return False, 1
    return True, every


def plot_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib can write (``FigureCanvasBase.get_supported_filetypes``)."""
    from matplotlib.backend_bases import FigureCanvasBase
    return tuple("." + k for k in sorted(FigureCanvasBase.get_supported_filetypes()))


def plot_file(path, option: str = "--plot") -> Path | None:
    """:func:`output_file` for a figure: the suffix must be a format matplotlib writes."""
    if path is None:
        return None
    if Path(path).is_dir():
        return output_file(path, option)      # refused: a directory
    sfx = Path(path).suffix.lower()
    ok = plot_suffixes()
    if sfx not in ok:
        raise ParameterError(f"`{option}` {str(path)!r}: matplotlib cannot write "
                             f"{sfx or 'a file without a suffix'}; end it in one of {', '.join(ok)}")
    return output_file(path, option)


#: Seconds without a finished chunk after which a compiled run says its kernel may be compiling.
COMPILE_NOTICE_S = 3.0


@contextlib.contextmanager
def progress_line(what: str, engine: str, *, notice_after_s: float = COMPILE_NOTICE_S):
    """The progress callback of a simulation command: ``what: NN.N %`` on one line of
    stderr, rewritten after each chunk and ended with the block.

    On the compiled engine (``engine`` "numba" or "auto"), when no chunk is done
    ``notice_after_s`` after the start, one line says why: the first use of a kernel
    variant on a machine compiles it (25-45 s on the 2-core machine), later runs load
    it from the disk cache. (A run whose first chunk is merely slow gets the same
    line, hence its "probably".)
    """
    import threading
    state = {"done": False}
    lock = threading.Lock()

    def notice() -> None:
        with lock:
            if not state["done"]:
                print(f"\r{what}: no chunk done after {notice_after_s:g} s: probably compiling the kernel "
                      "variant of this batch (its first use on this machine: 25-45 s; later runs load "
                      "it from the disk cache)", file=sys.stderr)

    timer = threading.Timer(notice_after_s, notice) if engine != "numpy" else None
    if timer is not None:
        timer.daemon = True

    def progress(frac: float) -> None:
        with lock:
            state["done"] = True
        if timer is not None:
            timer.cancel()
        print(f"\r{what}: {100 * frac:5.1f} %", end="", file=sys.stderr)

    if timer is not None:
        timer.start()
    try:
        yield progress
    finally:
        if timer is not None:
            timer.cancel()
        with lock:
            state["done"] = True
        print(file=sys.stderr)


def release_outputs(failed: bool) -> None:
    """End of a command: drop its locks; after a refusal also remove the empty
    folders the pre-checks created."""
    while _LOCKS:
        lk = _LOCKS.pop()
        lk.release()
        if failed:
            with contextlib.suppress(OSError):
                lk.path.unlink()
    while _CREATED:
        d = _CREATED.pop()
        if failed:
            with contextlib.suppress(OSError):
                d.rmdir()      # only when still empty


# ---------------------------------------------------------------- run size
def parse_bytes(text) -> float:
    """argparse type of ``--max-memory``: bytes, or a number with K, M, G or T (binary)."""
    m = re.fullmatch(r"\s*([0-9.eE+]+)\s*([KMGT]?)i?B?\s*", str(text), re.I)
    try:
        v = float(m[1]) * 1024 ** " KMGT".index((m[2] or " ").upper()) if m else float("nan")
    except ValueError:
        v = float("nan")
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive size such as 8G or 500M (got {text!r})")
    return v


def positive_steps(text) -> float:
    """argparse type of ``--max-steps``: a finite number of plant steps above 0."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of plant steps, e.g. 1e10 (got {text!r})")
    return v


def add_budget_args(p) -> None:
    """``--max-steps`` and ``--max-memory`` on a subcommand that runs simulations."""
    p.add_argument("--max-steps", type=positive_steps, default=DEFAULT_MAX_STEPS, metavar="N",
                   help=f"refuse a run of more plant steps (scenarios x steps) than this "
                        f"(default {DEFAULT_MAX_STEPS:.0e})")
    p.add_argument("--max-memory", type=parse_bytes, default=DEFAULT_MAX_MEMORY, metavar="SIZE",
                   help="refuse a run whose arrays need more memory than this, e.g. 16G (default 4G)")


def _size(n: float) -> str:
    for unit, f in (("PiB", 2 ** 50), ("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.3g} B"


def check_run_size(what: str, *, steps: float, memory: float = 0.0, args=None,
                   hint: str = "shorten --t-end, coarsen --dt or run fewer scenarios") -> None:
    """Refuse a run of more than ``--max-steps`` plant steps or ``--max-memory`` bytes
    (the estimates ``steps`` and ``memory``), naming the number and the flag."""
    max_steps = float(getattr(args, "max_steps", None) or DEFAULT_MAX_STEPS)
    max_mem = float(getattr(args, "max_memory", None) or DEFAULT_MAX_MEMORY)
    if not math.isfinite(steps) or steps > max_steps:
        raise ParameterError(f"{what} needs {steps:.3g} plant steps, more than --max-steps "
                             f"{max_steps:.3g}; {hint}, or raise --max-steps")
    if not math.isfinite(memory) or memory > max_mem:
        raise ParameterError(f"{what} needs about {_size(memory)} of memory, more than --max-memory "
                             f"{_size(max_mem)}; {hint}, or raise --max-memory")


# ---------------------------------------------------------------- simulate's checks
def simulate_seeds(text: str | None, one: str | None = None) -> list[int]:
    """``--seeds LIST|N`` or ``--seed N`` (one seed); default seed 0."""
    if text is not None and one is not None:
        raise ParameterError("give `--seed N` (one seed) or `--seeds LIST|N`, not both")
    if one is not None:
        return parse_seeds(one, "--seed", count=False)
    return [0] if text is None else parse_seeds(text, "--seeds")


def precheck_simulate(args, corners: int = 1) -> list[int]:
    """Every check of ``simulate`` that needs no model: the output folder (created,
    probed, locked), speed, seeds and the run's size (``corners`` quarter cars per
    scenario). Returns the seeds."""
    from .._validate import plausible_speed


    output_dir(args.out, "--out", lock=True)
    if args.speed is not None:
        plausible_speed("--speed", args.speed)
    seeds = simulate_seeds(args.seeds, getattr(args, "seed", None))
    road = str(getattr(args, "road", "") or "").strip().lower()
    if len(seeds) > 1 and road in ("bump", "zero") and getattr(args, "sensing", "true") != "estimated" \
            and not getattr(args, "preview_sensor", None):
        import warnings
        warnings.warn(f"--road {road} is the same for every seed: the {len(seeds)} seeds run "
                      f"{len(seeds)} identical scenarios (a seed changes only the sensors' and the preview "
                      "sensor's noise); give one seed, or a random road (eq22, iso-A..iso-H)")
    if args.t_end <= 0:
        raise ParameterError(f"`--t-end` must be positive [s] (got {args.t_end:g})")
    if args.dt <= 0:
        raise ParameterError(f"`--dt` must be positive [s] (got {args.dt:g})")
    if args.control_dt <= 0:
        raise ParameterError(f"`--control-dt` must be positive [s] (got {args.control_dt:g})")
    if getattr(args, "sensing", "true") == "estimated":
        from .._validate import plausible
        # The observer samples at --control-dt; its road model is of a car at --speed.
        plausible("--control-dt", args.control_dt, "sample_time")
        if args.speed is not None:
            plausible("--speed", args.speed, "road_model_speed")
    from .._validate import renamed
    from ..simulate.scenario import whole_steps
    try:        # a typed --t-end off the step grid would be rounded off unsaid
        whole_steps(args.t_end, args.dt)
    except ParameterError as exc:
        raise ParameterError(renamed(str(exc), {"t_end": "--t-end", "dt": "--dt"})) from None
    if args.control_dt > args.t_end:
        raise ParameterError(f"`--control-dt` ({args.control_dt:g} s) must not exceed `--t-end` ({args.t_end:g} s): "
                             "the law would sample once; give the controller sample time in s, e.g. 0.001")
    delays = no_repeats(parse_values(args.delay_ms, "--delay-ms"), "--delay-ms")
    design = [None] if args.design_delay_ms is None else no_repeats(
        parse_values(args.design_delay_ms, "--design-delay-ms"), "--design-delay-ms")
    from .._validate import plausible
    for opt, values in (("--delay-ms", delays), ("--design-delay-ms", design)):
        for d in values:
            if d is not None:
                plausible(opt, d, "delay_ms")
    text = args.controller if args.controller is not None else "passive"
    n_ctrl = len(comma_list(text, "--controller", unique=True)) \
        + len(getattr(args, "controller_file", []) or [])
    same_files(getattr(args, "controller_file", []) or [], "--controller-file")
    n = max(1, n_ctrl) * len(delays) * len(design) * len(seeds) * corners
    steps = n * (args.t_end / args.dt)
    record = bool(args.out) or str(args.record_every) != "auto"
    every = 1 if str(args.record_every) == "auto" else max(1, int(args.record_every)
                                                               if str(args.record_every).isdigit() else 1)
    samples = n * (args.t_end / args.dt) / every if record else 0.0
    if str(args.record_every) == "auto":
        samples = min(samples, 2 * RECORD_BUDGET)
    check_run_size(f"simulate ({n:g} scenario(s) of {args.t_end:g} s at dt {args.dt:g} s)",
                   steps=steps, memory=samples * 12 * 8, args=args)
    if getattr(args, "engine", None) == "numpy":
        warn_numpy_engine(args.t_end / args.dt)
    return seeds


#: Plant time steps per second of the numpy reference engine, whatever the batch (it steps
#: every scenario at once; 2-core AMD EPYC, 2026-12-18: 1e4 steps of 1 to 50 skyhook
#: scenarios in 5-6 s, of 5 pred_lqr ones in 9 s, start-up included).
NUMPY_STEPS_PER_S = 2e3


def warn_numpy_engine(time_steps: float) -> None:
    """One warning line when ``--engine numpy`` will take over a minute for ``time_steps``
    plant time steps (the reference engine is for checking, not for long runs). The
    estimate is a floor: a step of a large batch, or of the predictor laws (scalar on the
    numpy engine), takes longer."""
    seconds = time_steps / NUMPY_STEPS_PER_S
    if seconds > 60.0:
        import warnings
        warnings.warn(f"--engine numpy steps about {NUMPY_STEPS_PER_S:.0e} plant time steps per second, so "
                      f"this run's {time_steps:.3g} take {seconds / 60:.0f} min or more (more for large "
                      "batches and the predictor laws); the compiled engine "
                      "(--engine numba, or auto) runs them in seconds")


def say_seeds(seeds: list[int]) -> None:
    """Print the road seeds a run uses (stderr)."""
    contiguous = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    which = (f"seed {seeds[0]}" if len(seeds) == 1 else
             f"seeds {seeds[0]}..{seeds[-1]}" if contiguous else "seeds " + ",".join(map(str, seeds)))
    print(f"road {which} ({len(seeds)} seed(s))", file=sys.stderr)


def metric_text(value, scale: float = 1.0) -> str:
    """A metric for the text output: 3 decimals, or n/a for a null (diverged) one."""
    return "n/a" if value is None else f"{scale * value:.3f}"


def load_stops(path: str | Path):
    """The :class:`~mrsuspension.params.TravelStops` of a TOML file's ``[stops]`` table."""
    import tomllib

    from ..params import TravelStops
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"`--stops`: file {str(path)!r} does not exist; give a TOML file with a [stops] table")
    from .._files import read_text
    try:
        data = tomllib.loads(read_text(path, "stops file"))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"`--stops`: {path} is not valid TOML ({exc})") from None
    except ValueError as exc:
        raise ParameterError(f"`--stops`: {exc}") from None
    if set(data) != {"stops"}:
        raise ParameterError(f"`--stops`: {path} must hold one [stops] table (found {sorted(data)})")
    try:
        return TravelStops.from_dict(data["stops"])
    except ValueError as exc:      # a value's or a key's error: in the words of the file
        raise ParameterError(f"`--stops`: {path}: {exc}") from None


@contextlib.contextmanager
def naming(option: str):
    """Re-raise a file's errors (bad value, missing or unreadable file) as one
    ParameterError line that names ``option``."""
    try:
        yield
    except (ParameterError, OSError, ValueError) as exc:
        raise ParameterError(f"`{option}`: {exc}") from None


@contextlib.contextmanager
def options_named(names: dict[str, str]):
    """Re-raise a ParameterError whose message names a library parameter (```dt```) with
    the option that sets it instead (```--dt```): ``names`` maps the one to the other."""
    try:
        yield
    except ParameterError as exc:
        from .._validate import renamed
        text = str(exc)
        new = renamed(text, names)
        if new != text:
            exc.args = (new,) + exc.args[1:]
        raise


def named(func, **names):
    """``func(args)`` under :func:`options_named` (``names``: library parameter -> option)."""
    def run(args):
        with options_named(names):
            return func(args)
    run.__wrapped__ = func
    return run


def damper_option(path, option: str):
    """The damper of a ``--damper``-like option's file
    (:func:`mrsuspension.lab.load_damper`), its errors naming the option."""
    from ..lab import load_damper
    with naming(option):
        return load_damper(path)


def delay_file_option(args):
    """The ``--delay-file`` profile (:func:`mrsuspension.simulate.scenario.read_delay_file`) on
    the run's controller grid, or None; its errors name the option."""
    path = getattr(args, "delay_file", None)
    if path is None:
        return None
    from ..simulate.scenario import read_delay_file
    with naming("--delay-file"):
        return read_delay_file(path, args.control_dt, args.t_end)
