"""Screenshot built pages in headless Chromium, after checking their local links.

    python docs/tools/screenshot.py [docs/_build/html]

Writes ``docs/_build/screenshots/index.png`` and one PNG of a gallery page
(``auto_examples/plot_bump_passive_skyhook.html`` unless other pages are given
with ``--page``). The pages are served on a local port by
:mod:`http.server` while Chromium (Debian's ``chromium`` package,
``apt-get install chromium``) loads them, so a missing local file shows as a
404 in the server log; the script fails on any 404 and on any broken link
found by :mod:`check_links`.
"""
from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from check_links import broken_links  # noqa: E402

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--hide-scrollbars")
DEFAULT_PAGES = ("index.html", "auto_examples/plot_bump_passive_skyhook.html")


class _Handler(http.server.SimpleHTTPRequestHandler):
    errors: list = []

    def log_message(self, fmt, *args):  # quiet, but keep the failures
        # Chromium asks for /favicon.ico by itself; no page links it.
        if len(args) >= 2 and str(args[1]).startswith(("4", "5")) and self.path != "/favicon.ico":
            self.errors.append(f"{args[1]} {self.path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("site", nargs="?", default="docs/_build/html")
    ap.add_argument("--page", action="append", help="page to screenshot, relative to SITE (repeatable)")
    ap.add_argument("--out", default=None, help="folder of the PNGs (default: screenshots beside SITE)")
    ap.add_argument("--size", default="1280,1600", help="window size W,H in pixels")
    args = ap.parse_args(argv)
    site = Path(args.site).resolve()
    out = Path(args.out) if args.out else site.parent / "screenshots"
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("screenshot: chromium not found; install it with `apt-get install chromium`", file=sys.stderr)
        return 2
    bad = broken_links(site)
    for line in bad:
        print(f"broken link: {line}")
    out.mkdir(parents=True, exist_ok=True)
    handler = functools.partial(_Handler, directory=str(site))
    _Handler.errors = []
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    port = server.server_address[1]
    failed = bool(bad)
    try:
        for page in args.page or DEFAULT_PAGES:
            png = out / (Path(page).with_suffix(".png").name)
            with tempfile.TemporaryDirectory() as profile:
                cmd = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                       f"--window-size={args.size}", f"--screenshot={png}",
                       f"http://127.0.0.1:{port}/{page}"]
                run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            ok = run.returncode == 0 and png.is_file() and png.stat().st_size > 0
            print(f"{page} -> {png} ({'ok' if ok else 'FAILED: ' + run.stderr.strip()[-300:]})")
            failed |= not ok
    finally:
        server.shutdown()
    for err in _Handler.errors:
        print(f"HTTP {err}")
    failed |= bool(_Handler.errors)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
