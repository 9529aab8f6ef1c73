"""sweep-report (in progress)."""
from __future__ import annotations


def make_report(*a, **k):
    raise NotImplementedError
