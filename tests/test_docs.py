"""The documentation site builds with no warning, and every gallery script runs.

* ``test_gallery_script_runs``: each ``examples/gallery/plot_*.py`` runs
  in-process on matplotlib's Agg backend with ``MRSUSPENSION_GALLERY_FAST=1``
  (shorter records) and makes at least one figure, so an example cannot break
  silently.
* ``test_site_builds_without_warnings``: ``sphinx -W --keep-going`` (every
  warning is an error: broken cross-references, malformed docstrings) with
  the gallery's execution off (the scripts are the test above); then every
  name of every public ``__all__`` has its page, the CLI page lists every
  subcommand and option of the parser, and no local link of the built HTML is
  broken (``docs/tools/check_links.py``).

Skipped when Sphinx and its extensions (the ``docs`` extra) are not installed.
"""
from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
GALLERY = ROOT / "examples" / "gallery"
SCRIPTS = sorted(GALLERY.glob("plot_*.py"))


def test_there_are_gallery_scripts():
    assert 8 <= len(SCRIPTS) <= 12, [p.name for p in SCRIPTS]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_gallery_script_runs(script, monkeypatch, capsys):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.setenv("MRSUSPENSION_GALLERY_FAST", "1")
    monkeypatch.chdir(GALLERY)  # where sphinx-gallery runs them
    if "register_" in script.read_text(encoding="utf-8"):
        # A script that registers a law of its own runs in a process of its
        # own: the registry of this one (other tests, the site's CLI page)
        # must not see the example's name.
        import subprocess
        code = ("import runpy, matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt; "
                f"runpy.run_path({str(script)!r}, run_name='__main__'); "
                "assert plt.get_fignums(), 'no figure'")
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
        return
    plt.close("all")
    try:
        runpy.run_path(str(script), run_name="__main__")
        assert plt.get_fignums(), f"{script.name} made no figure"
    finally:
        plt.close("all")


def _api_names() -> dict[str, list[str]]:
    """Module -> the names of its ``__all__`` (``docs/_ext/api_pages.py``)."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from api_pages import public_names
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    return public_names()


def _parser_options(parser: argparse.ArgumentParser, prefix=()) -> list[tuple[tuple, str]]:
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for cmd, sub in action.choices.items():
                found.append((prefix, cmd))
                found += _parser_options(sub, prefix + (cmd,))
        elif action.option_strings and action.help is not argparse.SUPPRESS:
            found += [(prefix, opt) for opt in action.option_strings if opt.startswith("--")]
    return found


# The site build (about 35 s on the 2-core machine) is shared by the four tests that read
# the built site; they are slow tests (python -m pytest -m slow), outside the 5-minute CI run.
@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("sphinx")
    for ext in ("numpydoc", "sphinx_gallery", "sphinxarg", "myst_parser"):
        pytest.importorskip(ext)
    from sphinx.cmd.build import build_main

    out = tmp_path_factory.mktemp("html")
    doctrees = tmp_path_factory.mktemp("doctrees")
    code = build_main(["-W", "--keep-going", "-q", "-b", "html", "-d", str(doctrees),
                       "-D", "plot_gallery=0", str(DOCS), str(out)])
    return code, out


@pytest.mark.slow
def test_site_builds_without_warnings(site):
    code, _ = site
    assert code == 0, "sphinx -W --keep-going reported warnings (they are printed above)"


@pytest.mark.slow
def test_every_public_name_has_a_page(site):
    _, out = site
    missing = [f"{mod}.{n}" for mod, names in _api_names().items() for n in names
               if not (out / "api" / "generated" / f"{mod}.{n}.html").is_file()]
    assert not missing, missing


@pytest.mark.slow
def test_cli_page_lists_every_subcommand_and_option(site):
    from mrsuspension.cli import build_parser

    _, out = site
    page = (out / "cli.html").read_text(encoding="utf-8")
    options = _parser_options(build_parser())
    assert len(options) > 50
    # sphinx-argparse writes "--" as "--" inside <kbd>/<span> of the option list.
    missing = [(p, o) for p, o in options if o not in page]
    assert not missing, missing
    # the gallery's own example law is not a controller of the package
    assert "sky_ground_blend" not in page


@pytest.mark.slow
def test_no_broken_local_link(site):
    sys.path.insert(0, str(DOCS / "tools"))
    try:
        from check_links import broken_links
    finally:
        sys.path.remove(str(DOCS / "tools"))
    _, out = site
    assert broken_links(out) == []
