"""A PNG of a recording as the viewer shows it, without a display.

    python -m guia_viewer.screenshot out/demo.rrd out/demo.png [--time-s 60]

Starts a headless Rerun viewer, opens the recording and waits for it to load
(`rerun --headless x.rrd --screenshot-to x.png` can shoot before a large file
is loaded and give an empty picture), sets the time cursor (default: the
end), takes the screenshot and quits the viewer. Needs a GPU adapter (on a
headless Debian, Mesa's llvmpipe Vulkan driver does).
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from pathlib import Path

from guia_viewer.bridge import TIMELINE


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def screenshot(
    recording: str | Path,
    png: str | Path,
    *,
    time_s: float | None = None,
    settle_s: float = 0.5,
    rerun_path: str | None = None,
) -> int:
    """Write `png` from `recording` at `time_s` on the mesh clock (None: the end); its size."""
    import rerun.experimental as rrx

    src = Path(recording)
    if not src.is_file():
        raise FileNotFoundError(f"no recording at {src}")
    if rerun_path is None:
        candidate = Path(sys.executable).parent / "rerun"
        rerun_path = str(candidate) if candidate.exists() else None
    viewer = rrx.ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                    executable_path=rerun_path)  # fmt: skip
    try:
        viewer.open(str(src.resolve()))
        if time_s is None:
            viewer.set_time(TIMELINE, play_state="following")
        else:
            viewer.set_time(TIMELINE, duration=time_s, play_state="paused")
        time.sleep(settle_s)  # a frame or two for the new time
        data = viewer.take_screenshot()
    finally:
        viewer.quit()
    Path(png).write_bytes(data)
    return len(data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m guia_viewer.screenshot", description=__doc__)
    parser.add_argument("recording", help="an .rrd written by guia-viewer")
    parser.add_argument("png", help="where the PNG goes")
    parser.add_argument("--time-s", type=float, help="mesh-clock time to show (default: the end)")
    args = parser.parse_args(argv)
    try:
        size = screenshot(args.recording, args.png, time_s=args.time_s)
    except FileNotFoundError as exc:
        print(f"guia-viewer screenshot: {exc}", file=sys.stderr)
        return 2
    print(f"{args.png}: {size} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
