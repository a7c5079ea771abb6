"""Benchmark of the sound service's playback: CPU of a 3-minute MP3.

What guia-sound does (decode the whole clip once, then feed the card from
memory) against the baseline measured in the same run, the streaming the
seed found costly (decode as it plays, small buffers). Both play on
miniaudio's null backend, which pulls samples at the real pace as a card
would. Playback is measured for `--seconds` (default 15) and the decode for
the whole file; the figure is the share of one core over the clip's length.
Goal: cpu_percent_of_core < 2. Needs ffmpeg (to make the test MP3).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import miniaudio
from guia_sound.clips import decode, probe
from guia_sound.sinks import DeviceSink

GOAL_PERCENT = 2.0
CLIP_S = 180.0


def make_mp3(folder: Path) -> Path:
    if shutil.which("ffmpeg") is None:
        raise SystemExit("bench sound: ffmpeg not found (apt-get install ffmpeg)")
    out = folder / "three_minutes.mp3"
    subprocess.run(
        ["ffmpeg", "-loglevel", "error", "-y", "-f", "lavfi", "-i",
         f"sine=frequency=330:sample_rate=44100:duration={CLIP_S}", "-ac", "2",
         "-c:a", "libmp3lame", "-b:a", "128k", str(out)],
        check=True,
    )  # fmt: skip
    return out


def ours(path: Path, seconds: float) -> dict[str, float]:
    c0 = time.process_time()
    info = probe(path)
    clip = decode(info)
    decode_cpu = time.process_time() - c0
    sink = DeviceSink(backends=[miniaudio.Backend.NULL])
    c1, w1 = time.process_time(), time.monotonic()
    playback = sink.play(clip, lambda: 0.8, lambda: None)
    time.sleep(seconds)
    play_cpu, wall = time.process_time() - c1, time.monotonic() - w1
    playback.stop()
    total = decode_cpu + play_cpu / wall * info.duration_s
    return {
        "duration_s": info.duration_s,
        "decode_cpu_s": decode_cpu,
        "play_cpu_per_s": play_cpu / wall,
        "percent": 100 * total / info.duration_s,
    }


def streaming(path: Path, seconds: float) -> dict[str, float]:
    device = miniaudio.PlaybackDevice(backends=[miniaudio.Backend.NULL], buffersize_msec=10)
    stream = miniaudio.stream_file(str(path), frames_to_read=256)
    next(stream)
    c1, w1 = time.process_time(), time.monotonic()
    device.start(stream)
    time.sleep(seconds)
    play_cpu, wall = time.process_time() - c1, time.monotonic() - w1
    device.close()
    return {"play_cpu_per_s": play_cpu / wall, "percent": 100 * play_cpu / wall}


def _options(args: Any) -> Any:
    """`just bench sound --seconds N`: the dispatcher passes the remaining argv."""
    if not isinstance(args, list):
        return args if hasattr(args, "seconds") else argparse.Namespace(seconds=15.0)
    parser = argparse.ArgumentParser(prog="just bench sound")
    parser.add_argument(
        "--seconds", type=float, default=15.0, help="seconds of playback measured per method"
    )
    return parser.parse_args(args)


def run(args: Any) -> dict[str, Any]:
    seconds = _options(args).seconds
    with tempfile.TemporaryDirectory() as tmp:
        path = make_mp3(Path(tmp))
        a = ours(path, seconds)
        b = streaming(path, seconds)
    threading.Event().wait(0.1)
    print(
        f"sound playback, {a['duration_s']:.0f} s MP3 (128 kb/s stereo), "
        f"{seconds:.0f} s played each"
    )
    print(f"{'method':<40}{'decode CPU s':>14}{'play CPU %':>12}{'% of core':>11}")
    print(
        f"{'stream, 256-frame reads (baseline)':<40}{'-':>14}"
        f"{b['percent']:>12.2f}{b['percent']:>11.2f}"
    )
    print(
        f"{'decode whole, play from memory (ours)':<40}{a['decode_cpu_s']:>14.2f}"
        f"{100 * a['play_cpu_per_s']:>12.2f}{a['percent']:>11.2f}"
    )
    ratio = b["percent"] / a["percent"] if a["percent"] > 0 else float("inf")
    verdict = "ok" if a["percent"] < GOAL_PERCENT else "ABOVE GOAL"
    print(
        f"baseline / ours: {ratio:.1f}x; goal < {GOAL_PERCENT:.0f} % of a core: "
        f"{a['percent']:.2f} % ({verdict})"
    )
    return {
        "cpu_percent_of_core": round(a["percent"], 3),
        "decode_cpu_s": round(a["decode_cpu_s"], 3),
        "play_cpu_percent": round(100 * a["play_cpu_per_s"], 3),
        "streaming_baseline_percent": round(b["percent"], 3),
        "baseline_ratio": round(ratio, 2),
        "goal_percent": GOAL_PERCENT,
    }


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(sys.argv[1:])))
