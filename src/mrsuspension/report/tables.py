"""Side-by-side tables: the paper's value, ours and the ratio ours/paper."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Table", "ratio"]


def ratio(ours, paper):
    """ours / paper, or None where either is missing or the paper's is zero."""
    if ours is None or paper is None or paper == 0:
        return None
    if isinstance(ours, float) and not math.isfinite(ours):
        return None
    return ours / paper


def _fmt(v, digits=4):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        return f"{v:.{digits}g}"
    return str(v)


@dataclass
class Table:
    """A titled table with a header; rendered to CSV and markdown."""

    name: str
    title: str
    header: list
    rows: list = field(default_factory=list)
    note: str = ""

    def add(self, *row) -> None:
        self.rows.append(list(row))

    def write_csv(self, folder: Path) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{self.name}.csv"
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.header)
            for r in self.rows:
                w.writerow(["" if v is None else v for v in r])
        return path

    def markdown(self) -> str:
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.header) + " |",
                 "|" + "---|" * len(self.header)]
        for r in self.rows:
            lines.append("| " + " | ".join(_fmt(v) for v in r) + " |")
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"
