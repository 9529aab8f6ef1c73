"""The shipped files stand on their own.

A user gets ``src/``, ``tests/``, ``examples/``, ``benchmarks/``, ``docs/`` and
``README.md``, nothing else: no file may point at a path outside the
repository, at the planning documents of its authors, or at issue numbers of
a tracker the user cannot see. References go to the paper's equations and
tables (Zhu et al., IEEE Access 2022), to the literature, or to
``docs/errata.md``.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("src", "tests", "examples", "benchmarks", "docs")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".rst", ".json", ".yaml", ".yml"}
#: Written by the site build (autosummary pages, the gallery, the HTML) from the checked
#: sources and ignored by git: a clean clone has none of them.
GENERATED = ("docs/api", "docs/auto_examples", "docs/_build", "docs/sg_execution_times.rst")

# Built from pieces so that this file does not match itself.
_FORBIDDEN = [
    ("planning notes", re.compile(re.escape("NOTES" + ".md"))),
    ("architecture notes", re.compile(re.escape("ARCHITECTURE" + ".md"))),
    ("style notes", re.compile(re.escape("STYLE" + ".md"))),
    ("a directory beside the repository", re.compile(r"(?<![\w-])" + "shared" + r"/")),
    ("the authors' brief", re.compile(r"(?i)\bthe " + "brief" + r"\b")),
    ("an issue number", re.compile(r"(?i)\b(issue|ticket|bug)s?\s*(no\.?\s*|#\s*)?\d+")),
    ("an issue number", re.compile(r"(?i)\bgh-\d+\b")),
    ("a path above the repository", re.compile(r"(?<![\w.])\.\./")),
    ("an absolute path outside the repository",
     re.compile(r"(?<![\w:/.~-])/(work|home|root|Users|mnt|tmp|opt|srv|scratch)/")),
]


def shipped_files() -> list[Path]:
    files = [ROOT / "README.md"] if (ROOT / "README.md").is_file() else []
    for top in SHIPPED:
        base = ROOT / top
        if not base.is_dir():
            continue
        for p in sorted(base.rglob("*")):
            rel = p.relative_to(ROOT)
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts \
                    and not any(part.startswith(".") for part in rel.parts) \
                    and not any(rel.as_posix() == g or rel.as_posix().startswith(g + "/") for g in GENERATED):
                files.append(p)
    return files


def test_there_are_shipped_files_to_check():
    names = {p.relative_to(ROOT).as_posix() for p in shipped_files()}
    assert "README.md" in names and "docs/errata.md" in names
    assert any(n.startswith("src/mrsuspension/") for n in names)


@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_reference_outside_the_repository(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    found = []
    for lineno, line in enumerate(text.splitlines(), 1):
        for what, pattern in _FORBIDDEN:
            m = pattern.search(line)
            if m:
                found.append(f"{path.relative_to(ROOT)}:{lineno}: {what} ({m.group(0)!r})")
    assert not found, "\n".join(found)


def test_the_self_check_catches_each_kind():
    """Each pattern fires on an example of what it forbids (and not on a plain line)."""
    bad = ["see " + "NOTES" + ".md section 2", "(" + "ARCHITECTURE" + ".md)", "STYLE" + ".md says",
           ".." + "/" + "sha" + "red/paper", "as the " + "brief asks", "fixes " + "iss" + "ue 15",
           "Iss" + "ue #" + "4", "open('" + ".." + "/data.csv')", "/" + "work/main/src",
           "/" + "home/user/x"]
    for line in bad:
        assert any(p.search(line) for _, p in _FORBIDDEN), line
    for line in ("Eq. 22 of Zhu et al. (2022)", "docs/errata.md §2", "scenario #0: diverged",
                 "https://doi.org/10.1109/ACCESS.2022.3173605", "a/b/c.py", "N(0,1)/sqrt(2 dt)"):
        assert not any(p.search(line) for _, p in _FORBIDDEN), line


def test_errata_name_tests_that_exist():
    """Every ``tests/x.py::name`` that docs/errata.md cites is a test function of that file;
    a bare ``name`` after a cited file refers to the same file."""
    text = (ROOT / "docs" / "errata.md").read_text(encoding="utf-8")
    cited = 0
    for block in re.findall(r"`tests/[^`]+`(?:,?\s*(?:and\s*)?`[a-z_0-9]+`)*", text):
        names = re.findall(r"`([^`]+)`", block)
        path, first = names[0].split("::")
        source = (ROOT / path).read_text(encoding="utf-8")
        for name in [first, *names[1:]]:
            cited += 1
            assert re.search(rf"^def {re.escape(name)}\(", source, re.M), f"{path}::{name} does not exist"
    assert cited >= 30
