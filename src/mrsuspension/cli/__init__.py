"""The ``mrsuspension`` command line: thin wrappers that parse, call one
function and print JSON or write files.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``; the module sets ``func`` on its parser.
"""
from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings
from functools import partial

from ..errors import MrSuspensionError, ParameterError

# (module, purpose) -- the order is the order of ``mrsuspension --help``.
_SUBCOMMAND_MODULES = (
    "simulate",
    "reproduce",
    "design",
    "margin",
    "damper",
    "compare",
    "sweep",
    "bound",
    "tune",
    "freq",
    "runtime",
    "export",
)


def build_parser() -> argparse.ArgumentParser:
    from ._args import Parser
    parser = Parser(
        prog="mrsuspension",
        description="Delay-aware control of MR-damper semi-active suspensions.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # subcommand not built yet
            raise
        module.register(sub)
    return parser


#: A negative number in exponent form (-1e-3, -2.5E+2): argparse takes it for an option
#: (its own test for negative numbers knows only -1 and -0.5), so ``--sample-time -1e-3``
#: failed with argparse's "expected one argument" instead of the option's own check.
_NEGATIVE_EXPONENT = re.compile(r"-(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--opt -1e-3`` as ``--opt=-1e-3`` (see :data:`_NEGATIVE_EXPONENT`)."""
    out: list[str] = []
    for tok in argv:
        if (out and _NEGATIVE_EXPONENT.fullmatch(tok) and out[-1].startswith("--") and "=" not in out[-1]):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from ._args import release_outputs
    failed = True
    with warnings.catch_warnings():
        if not os.environ.get("MRSUSPENSION_DEBUG"):
            warnings.showwarning = partial(_show_warning, args.command)
        try:
            rc = _run(args)
            failed = False
            return rc
        except KeyboardInterrupt as exc:
            # Ctrl-C: no traceback; a sweep says how to resume (SweepInterruptedError).
            print(f"mrsuspension {args.command}: {_one_line(exc) if str(exc) else 'interrupted'}",
                  file=sys.stderr)
            return 130
        except (MrSuspensionError, OSError, ValueError) as exc:
            # Bad input or an unusable file: one clear line, no traceback (the message
            # names the parameter or the path). A TypeError or any other exception from
            # the package's own code is a bug and keeps its traceback.
            # MRSUSPENSION_DEBUG=1 shows the traceback of these too.
            if os.environ.get("MRSUSPENSION_DEBUG"):
                raise
            print(f"mrsuspension {args.command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        finally:
            release_outputs(failed)


def _show_warning(command: str, message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line naming the command (not the source line that raised it;
    MRSUSPENSION_DEBUG=1 keeps Python's own format)."""
    print(f"mrsuspension {command}: warning: {' '.join(str(message).split())}",
          file=sys.stderr if file is None else file)


#: Options naming an input file (or module, or address): an empty value ("--damper ''", an
#: unset shell variable) read as "not given" and ran with the default instead.
_INPUT_OPTIONS = ("damper", "model_damper", "sensors", "stops", "vehicle", "model_vehicle", "preview_sensor",
                  "delay_file", "current_file", "controller_file", "law_module", "scheduler")


def _refuse_empty_inputs(args) -> None:
    for dest in _INPUT_OPTIONS:
        v = getattr(args, dest, None)
        for x in (v if isinstance(v, list) else [v]):
            if isinstance(x, str) and not x.strip():
                raise ParameterError(f"`--{dest.replace('_', '-')}` is empty; give a "
                                     + ("scheduler address" if dest == "scheduler" else
                                        "module or file" if dest == "law_module" else "file name")
                                     + ", or leave the option out")


def _run(args) -> int:
    """The command's own function, after loading the ``--law-module`` modules; its exit code."""
    _refuse_empty_inputs(args)
    if getattr(args, "law_module", None):
        from ..control.registry import load_law_module
        for spec in args.law_module:
            try:
                load_law_module(spec)
            except SystemExit as exc:      # the module's own exit: not this command's result
                raise ParameterError(f"`--law-module` {spec!r} called sys.exit({exc.code!r}) while it was "
                                     "imported; a law module should only define and register laws") from None
    return int(args.func(args) or 0)


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line; an OSError names its file."""
    if isinstance(exc, OSError) and not isinstance(exc, MrSuspensionError) and exc.strerror:
        where = f" {exc.filename!r}" if exc.filename else ""
        text = f"cannot use{where}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
