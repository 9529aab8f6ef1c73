"""The parser of the ``mrsuspension`` command, for sphinx-argparse.

The help texts are plain text written for ``--help``; sphinx-argparse reads
them as reStructuredText, where ``|x|`` is a substitution and a lone ``*``
starts emphasis. :func:`parser` returns the package's own parser
(:func:`mrsuspension.cli.build_parser`) with those characters escaped in
every description and help string, so the page shows what ``--help`` prints.
"""
from __future__ import annotations

import argparse
import re

from mrsuspension.cli import build_parser

_SPECIAL = re.compile(r"([|*\\])")


def _escape(text):
    return _SPECIAL.sub(r"\\\1", text) if isinstance(text, str) else text


def _walk(p: argparse.ArgumentParser, seen: set) -> None:
    if id(p) in seen:
        return
    seen.add(id(p))
    p.description = _escape(p.description)
    p.epilog = _escape(p.epilog)
    for action in p._actions:
        if action.help is not argparse.SUPPRESS:
            action.help = _escape(action.help)
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                choice.help = _escape(choice.help)
            for sub in action.choices.values():
                _walk(sub, seen)


def _build() -> argparse.ArgumentParser:
    p = build_parser()
    _walk(p, set())
    return p


_SNAPSHOT: argparse.ArgumentParser | None = None


def snapshot() -> None:
    """Build the parser now, before the gallery runs.

    ``conf.py`` calls this: a gallery example that registers a controller of
    its own would otherwise add it to the parser's list of controllers, and the
    reference would list a name the package does not have.
    """
    global _SNAPSHOT
    _SNAPSHOT = _build()


def parser() -> argparse.ArgumentParser:
    """:func:`mrsuspension.cli.build_parser` with its help texts escaped for reST."""
    return _SNAPSHOT if _SNAPSHOT is not None else _build()
