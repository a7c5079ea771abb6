"""`just edit-map [PATH]`: serve the map editor on 127.0.0.1 and open it in a browser."""

from __future__ import annotations

import argparse
import os
import sys
import threading
import webbrowser
from pathlib import Path

from .server import EditorServer


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="guia-map-editor",
        description="Edit a map (the seed's map XML) and its tour in a browser page.",
    )
    parser.add_argument("map", nargs="?", help="map file to open (or create on first save)")
    parser.add_argument("--tour", help="tour file (default: tour.xml beside the map, if any)")
    parser.add_argument(
        "--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)"
    )
    parser.add_argument("--no-browser", action="store_true", help="only print the address")
    args = parser.parse_args(argv)
    # Relative paths (on the command line and typed in the page) are from here; `just`
    # runs recipes from the repository root.
    base_dir = Path.cwd().resolve()
    try:
        server = EditorServer(
            port=args.port, base_dir=base_dir, map_path=args.map, tour_path=args.tour
        )
    except OSError as err:
        print(
            f"guia-map-editor: cannot listen on 127.0.0.1:{args.port}: {err.strerror}",
            file=sys.stderr,
        )
        return 2
    print(f"guia map editor: {server.url}  (Ctrl+C to stop)", flush=True)
    if server.reachability.planner is None:
        print(
            f"  reachability checks off: guia-plan not found ({server.reachability.searched})",
            flush=True,
        )
    if not args.no_browser and _has_display():
        threading.Thread(target=webbrowser.open, args=(server.url,), daemon=True).start()
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
