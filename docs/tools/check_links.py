"""Check the local links of a built HTML site: every ``href`` and ``src`` that
points inside the site must name an existing file, and its ``#fragment`` an
``id`` on that page.

    python docs/tools/check_links.py docs/_build/html

Prints one line per broken link and exits 1 if there is any. Links with a
scheme (``https:``, ``mailto:``, ...) are external and not followed: the
build machine may have no network.
"""
from __future__ import annotations

import html
import re
import sys
from pathlib import Path
from urllib.parse import unquote, urlsplit

_LINK = re.compile(r"""<(?:a|link|img|script|source|iframe)\b[^>]*?\s(?:href|src)\s*=\s*["']([^"']*)["']""",
                   re.I)
_ID = re.compile(r"""\s(?:id|name)\s*=\s*["']([^"']*)["']""", re.I)


def _ids(path: Path, cache: dict) -> set:
    if path not in cache:
        cache[path] = {html.unescape(m) for m in _ID.findall(path.read_text(encoding="utf-8", errors="replace"))}
    return cache[path]


def broken_links(root: str | Path) -> list[str]:
    """Every broken local link under ``root``, as ``page: link (reason)``."""
    root = Path(root).resolve()
    pages = sorted(root.rglob("*.html"))
    if not pages:
        return [f"{root}: no HTML page"]
    ids: dict = {}
    bad = []
    for page in pages:
        text = page.read_text(encoding="utf-8", errors="replace")
        for raw in set(_LINK.findall(text)):
            link = html.unescape(raw).strip()
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or not link:
                continue
            target = page if not parts.path else (page.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            rel = page.relative_to(root).as_posix()
            if not target.is_file():
                bad.append(f"{rel}: {link} (no such file)")
                continue
            if root not in target.parents:
                bad.append(f"{rel}: {link} (outside the site)")
                continue
            frag = unquote(parts.fragment)
            if frag and target.suffix == ".html" and frag not in _ids(target, ids):
                bad.append(f"{rel}: {link} (no id {frag!r} on the page)")
    return bad


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    root = args[0] if args else "docs/_build/html"
    bad = broken_links(root)
    for line in bad:
        print(line)
    n = len(list(Path(root).rglob("*.html")))
    print(f"{n} pages, {len(bad)} broken local links")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
