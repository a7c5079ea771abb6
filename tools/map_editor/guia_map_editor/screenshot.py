"""Screenshot of the editor with a map loaded, in headless Chromium (for docs and reviews).

    .venv/bin/python -m guia_map_editor.screenshot maps/museo/map.xml /tmp/museo.png

Uses Debian's ``/usr/bin/chromium`` (or ``--chromium PATH``) through Playwright; it never
downloads a browser.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .server import EditorServer

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="guia_map_editor.screenshot", description=__doc__)
    parser.add_argument("map", help="map file to load")
    parser.add_argument("out", help="PNG file to write")
    parser.add_argument("--tour", help="tour file (default: tour.xml beside the map)")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--width", type=int, default=1500)
    parser.add_argument("--height", type=int, default=900)
    parser.add_argument("--wait-s", type=float, default=4.0, help="time for the live checks")
    args = parser.parse_args(argv)
    if not Path(args.chromium).exists():
        print(f"screenshot: {args.chromium} not found (install Debian's chromium)", file=sys.stderr)
        return 2
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("screenshot: playwright is not installed in this venv", file=sys.stderr)
        return 2
    server = EditorServer(port=0, base_dir=Path.cwd(), map_path=args.map, tour_path=args.tour)
    server.start_in_thread()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": args.width, "height": args.height})
            page.goto(server.url)
            page.wait_for_function("() => window.guiaEditor !== undefined")
            page.wait_for_timeout(args.wait_s * 1000)
            page.screenshot(path=args.out)
            print(f"{args.out}: {page.text_content('#message')}")
            print(f"problems: {page.inner_text('#issues')}")
            print(f"reachability: {page.text_content('#reach-status')}")
            browser.close()
    finally:
        server.shutdown()
        server.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
