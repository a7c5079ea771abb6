"""Benchmark of the PIC serial link: throughput, command latency, and the fault run.

A real pty pair (socat) with the emulated PIC on its far end at 115200 baud,
the bridge's host link (`PicLink`) on the near end. Baselines from the
line itself, in the same units: the frames per second 115200 baud can carry
for one command frame plus its ACK, and the time those bytes take on the
wire. The telemetry: what an idle PIC sends (odometry, progress and ACK
state at 20 Hz, obstacles and the raw range ring at 10 Hz, battery and
bumpers at 1 Hz), measured against the line and the worst case (30
obstacles a scan) worked out from the frame sizes. The fault run: 10 000
commands with 5 % of bytes corrupted and 2 % dropped (both ways); every
command must be delivered or reported, and none acted on that was not sent
(checked against the PIC's log of what it did). Needs socat.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from guia_pic_bridge.serial_port import LinkCallbacks, LinkConfig, PicLink
from guia_testing.rig import EmulatedPic, PtyPair, check_acted
from guia_wire import protocol as p
from guia_wire.framing import OVERHEAD

BAUD = 115200


class _Counter:
    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.delivered: dict[Any, float] = {}
        self.failed: dict[Any, str] = {}
        self.telemetry: dict[str, int] = {}

    def callbacks(self) -> LinkCallbacks:
        return LinkCallbacks(delivered=self._ok, failed=self._bad, telemetry=self._telemetry)

    def _telemetry(self, msg: Any, _t: float) -> None:
        name = type(msg).__name__
        self.telemetry[name] = self.telemetry.get(name, 0) + 1

    def _ok(self, token: Any) -> None:
        with self.cond:
            self.delivered[token] = time.monotonic()
            self.cond.notify_all()

    def _bad(self, token: Any, reason: str) -> None:
        with self.cond:
            self.failed[token] = reason
            self.cond.notify_all()

    def wait(self, n: int, timeout_s: float) -> bool:
        with self.cond:
            return self.cond.wait_for(
                lambda: len(self.delivered) + len(self.failed) >= n, timeout_s
            )


def _session(tmp: Path, *pic_args: str):
    pair = PtyPair(tmp)
    pic = EmulatedPic(pair.device, tmp, "--baud", str(BAUD), *pic_args)
    counter = _Counter()
    link = PicLink(LinkConfig(port=pair.host, baud=BAUD), counter.callbacks())
    link.start()
    deadline = time.monotonic() + 15
    while not (link.alive and link.sender.synced):
        if time.monotonic() > deadline:
            raise SystemExit("bench serial: the emulated PIC never answered")
        time.sleep(0.02)
    return pair, pic, link, counter


def _close(pair, pic, link) -> dict:
    link.close()
    stats = pic.stop()
    pair.close()
    return stats


def _commands(n: int) -> list:
    return [p.Velocity((i % 300) / 1000.0, -(i % 50) / 100.0) for i in range(n)]


def throughput(tmp: Path, n: int) -> dict[str, float]:
    pair, pic, link, counter = _session(tmp)
    out0 = link.stats.bytes_out
    t0 = time.monotonic()
    for i, c in enumerate(_commands(n)):
        link.send(c, i)
    counter.wait(n, 120)
    wall = time.monotonic() - t0
    sent_bytes = link.stats.bytes_out - out0
    _close(pair, pic, link)
    return {"frames_per_s": len(counter.delivered) / wall, "bytes_out": sent_bytes, "wall_s": wall}


def latency(tmp: Path, n: int) -> list[float]:
    pair, pic, link, counter = _session(tmp)
    samples = []
    for i, c in enumerate(_commands(n)):
        t0 = time.monotonic()
        link.send(c, i)
        counter.wait(i + 1, 5)
        if i in counter.delivered:
            samples.append(counter.delivered[i] - t0)
    _close(pair, pic, link)
    return samples


def telemetry_budget(ring_sensors: int = 16, ranges_per_frame: int = 4) -> dict[str, float]:
    """Bytes/s the PIC sends at its periods, from the frame sizes (proto/SERIAL.md)."""

    def frame(msg: Any) -> int:
        return OVERHEAD + len(msg.pack())

    parts = -(-ring_sensors // ranges_per_frame)
    ranges = sum(
        frame(p.Ranges(0, i, parts, 0, 0, 0, 0, (1.0,) * min(ranges_per_frame, ring_sensors)))
        for i in range(parts)
    )
    at_20_hz = frame(p.Odometry(0, 0, 0, 0)) + frame(p.Progress(0, 0, 0, False)) + frame(p.Ack(0))
    obstacle = frame(p.Obstacles(0, 0, 1, (p.Obstacle(0, 0, 0),)))
    at_1_hz = frame(p.BatteryState(1, 12, False)) + frame(p.BumperState((False,) * 4))
    base = 20 * at_20_hz + at_1_hz
    return {
        "ranges_b_s": 10 * ranges,
        "typical_b_s": base + 10 * 8 * obstacle + 10 * ranges,  # 8 obstacles a scan
        "worst_b_s": base + 10 * p.MAX_OBSTACLES_PER_SCAN * obstacle + 10 * ranges,
    }


def telemetry(tmp: Path, seconds: float) -> dict[str, Any]:
    """What an idle PIC in an empty room sends (one empty OBSTACLES frame a scan)."""
    pair, pic, link, counter = _session(tmp)
    in0, t0 = link.stats.bytes_in, time.monotonic()
    counts0 = dict(counter.telemetry)
    time.sleep(seconds)
    wall = time.monotonic() - t0
    got = {k: (v - counts0.get(k, 0)) / wall for k, v in counter.telemetry.items()}
    bytes_in = link.stats.bytes_in - in0
    _close(pair, pic, link)
    return {"bytes_per_s": bytes_in / wall, "frames_per_s": got}


def fault_run(tmp: Path, n: int) -> dict[str, Any]:
    pair, pic, link, counter = _session(tmp, "--corrupt", "0.05", "--drop", "0.02")
    sent = [
        [p.Velocity((i % 300) / 1000.0, 0.0), p.Stop(), p.Teleop(1 + i % 9, 0.5)][i % 3]
        for i in range(n)
    ]
    t0 = time.monotonic()
    for i, c in enumerate(sent):
        link.send(c, i)
    finished = counter.wait(n, 600)
    wall = time.monotonic() - t0
    decoder = link.decoder.stats
    stats = _close(pair, pic, link)
    check = check_acted(sent, set(counter.delivered), set(counter.failed), pic.acted_lines())
    return {
        "finished": finished,
        "wall_s": wall,
        "delivered": len(counter.delivered),
        "reported": len(counter.failed),
        **check,
        "pic_corrupt_frames": stats.get("decoder", {}).get("corrupt", 0),
        "host_corrupt_frames": decoder.corrupt,
        "bytes_corrupted": stats["rx_faults"]["corrupted"] + stats["tx_faults"]["corrupted"],
        "bytes_dropped": stats["rx_faults"]["dropped"] + stats["tx_faults"]["dropped"],
    }


def _options(args: Any) -> Any:
    """`just bench serial --commands N`: the dispatcher passes the remaining argv."""
    if not isinstance(args, list):
        return args if hasattr(args, "commands") else argparse.Namespace(commands=10000)
    parser = argparse.ArgumentParser(prog="just bench serial")
    parser.add_argument("--commands", type=int, default=10000, help="commands in the fault run")
    return parser.parse_args(args)


def run(args: Any) -> dict[str, Any]:
    n = _options(args).commands
    bytes_per_s = BAUD / 10
    cmd_frame = OVERHEAD + len(p.Velocity(0, 0).pack())
    ack_frame = OVERHEAD + len(p.Ack(0).pack())
    limit_fps = bytes_per_s / cmd_frame  # one direction carries the commands
    wire_ms = 1000 * (cmd_frame + ack_frame) / bytes_per_s
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        for sub in ("a", "b", "c", "d"):
            (tmp / sub).mkdir()
        thr = throughput(tmp / "a", 3000)
        lat = latency(tmp / "b", 300)
        tel = telemetry(tmp / "d", 3.0)
        faults = fault_run(tmp / "c", n)
    budget = telemetry_budget()
    utilisation = thr["bytes_out"] / (thr["wall_s"] * bytes_per_s)
    p50 = 1000 * statistics.median(lat)
    p99 = 1000 * sorted(lat)[int(0.99 * (len(lat) - 1))]
    rows = [
        ("clean line, commands/s (VELOCITY frames)", limit_fps, thr["frames_per_s"], "{:>12.0f}"),
        ("command latency p50, ms (one at a time)", wire_ms, p50, "{:>12.2f}"),
        ("command latency p99, ms", wire_ms, p99, "{:>12.2f}"),
    ]
    print(f"PIC serial link over a pty at {BAUD} baud (emulated PIC, {bytes_per_s:.0f} B/s)")
    print(f"{'measure':<44}{'line limit':>12}{'measured':>12}{'ratio':>8}")
    for name, limit, value, fmt in rows:
        print(f"{name:<44}" + fmt.format(limit) + fmt.format(value) + f"{value / limit:>8.2f}")
    print(f"line utilisation (host to PIC, clean run): {100 * utilisation:.0f} %")
    ranges_fps = tel["frames_per_s"].get("Ranges", 0.0)
    print(
        f"telemetry (PIC to host, idle, empty room): {tel['bytes_per_s']:.0f} B/s measured, "
        f"{ranges_fps:.0f} RANGES frames/s ({budget['ranges_b_s']:.0f} B/s); from the frame "
        f"sizes {budget['typical_b_s']:.0f} B/s with 8 obstacles a scan, "
        f"{budget['worst_b_s']:.0f} B/s with 30 "
        f"({100 * budget['worst_b_s'] / bytes_per_s:.0f} % of the line)"
    )
    print(
        f"fault run: {n} commands, 5 % bytes corrupted + 2 % dropped both ways, "
        f"{faults['wall_s']:.0f} s: {faults['delivered']} delivered, "
        f"{faults['reported']} reported, {faults['corrupt_acted']} corrupt acted, "
        f"{faults['lost_unreported']} lost unreported ({faults['bytes_corrupted']} bytes "
        f"corrupted, {faults['bytes_dropped']} dropped; "
        f"{faults['pic_corrupt_frames'] + faults['host_corrupt_frames']} bad frames refused)"
    )
    return {
        "frames_per_s": round(thr["frames_per_s"], 1),
        "line_limit_frames_per_s": round(limit_fps, 1),
        "line_utilisation": round(utilisation, 3),
        "command_latency_p50_ms": round(p50, 2),
        "command_latency_p99_ms": round(p99, 2),
        "wire_time_ms": round(wire_ms, 2),
        "corrupt_acted": faults["corrupt_acted"],
        "lost_unreported": faults["lost_unreported"],
        "fault_delivered": faults["delivered"],
        "fault_reported": faults["reported"],
        "fault_wall_s": round(faults["wall_s"], 1),
        "telemetry_b_s": round(tel["bytes_per_s"], 1),
        "ranges_frames_per_s": round(ranges_fps, 1),
        "telemetry_typical_b_s": round(budget["typical_b_s"]),
        "telemetry_worst_b_s": round(budget["worst_b_s"]),
    }


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(sys.argv[1:])))
