"""`guia-emulated-pic`: a PIC on the far end of a virtual serial pair.

    socat pty,raw,echo=0,link=/tmp/pic-host pty,raw,echo=0,link=/tmp/pic-dev &
    guia-emulated-pic --port /tmp/pic-dev --map maps/museo/map.xml --corrupt 0.05 --drop 0.02
    guia-pic-bridge --port /tmp/pic-host ...

It runs the simulator's world (every `guia-sim` world parameter is accepted)
behind the serial protocol, at the line's own speed (`--baud`), and damages
the line both ways: corrupted, dropped and duplicated bytes, delayed writes.
`SIGUSR1` toggles a silent line (cable pulled: nothing in, nothing out);
`SIGUSR2` power-cycles the PIC. SIGTERM/SIGINT end it, writing the
statistics as JSON to `--stats-file` if given.

Time: real time by default (the PIC is hardware). With `--speedup X` it
runs X sim seconds per wall second, as the simulator does: the world, the
firmware's periods and watchdog, the line's pacing (`--baud` bits per *sim*
second) and the faults' delays are all on its sim clock, which `--truth`
publishes on `clock`; a bridge on the mesh's sim clock follows it. A loop
that falls more than `MAX_STEP_S` behind (the machine is busy) slows the
clock down rather than jump the world ahead in silence. With `--truth` and
`--pace-lead-s` > 0 it keeps the simulator's pace (`MeshPace`): sim time
runs at most that far past the newest scan the local planner answered.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import select
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path

import serial
from guia.base.v1.base_pb2 import SensedObstacles
from guia.map.v1.map_pb2 import LocalObstacles
from guia_mesh import Node, add_mesh_args, keys, parse_bool
from guia_sim.config import add_sim_args, build_world
from guia_sim.pace import PlannerPace
from guia_sim.pacer import Pacer
from guia_sim.truth import Truth, TruthCadence
from guia_wire.faults import FaultConfig, FaultInjector
from guia_wire.pacing import LinePacer

from .firmware import FirmwareParams, PicFirmware

# The most sim time one loop may advance: under the firmware's and the bridge's
# 0.5 s timeouts, so a stalled loop is not mistaken for a silent line.
MAX_STEP_S = 0.2
# Held for the planner's answer, a scan goes out again this often (wall s): the
# line may have lost the one waited for.
PACE_RESEND_S = 0.25


def start_socat(host_link: str, device_link: str) -> subprocess.Popen:
    """A pty pair: `host_link` for the bridge, `device_link` for us. Raises OSError."""
    socat = shutil.which("socat")
    if socat is None:
        raise OSError("socat is not installed (apt-get install socat)")
    proc = subprocess.Popen(
        [socat, f"pty,raw,echo=0,link={host_link}", f"pty,raw,echo=0,link={device_link}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 5.0
    while not (os.path.exists(host_link) and os.path.exists(device_link)):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise OSError(f"socat made no pty pair at {host_link} / {device_link}")
        time.sleep(0.01)
    return proc


class MeshPace:
    """The simulator's pace (`guia_sim.pace`) on what the planner sees: the
    frames are the bridge's `sensors/obstacles` (the scans that got through
    the line, stamped on the mesh clock) and the answers its
    `map/local_obstacles`, so both are on one clock and a scan the line lost
    is not waited for. A frame stamped where the last one was (the bridge's
    clock held with the world) is a scan sent again, which does not put off
    giving a silent planner up."""

    def __init__(self, node: Node, lead_s: float) -> None:
        log = node.log
        self._lock = threading.Lock()
        self._pace = PlannerPace(
            lead_s, on_change=lambda on: log.info("pacing on the local planner", on=on)
        )
        node.subscribe(keys.SENSORS_OBSTACLES, SensedObstacles, self._on_frame)
        node.subscribe(keys.MAP_LOCAL_OBSTACLES, LocalObstacles, self._on_answer)

    def _on_frame(self, msg: SensedObstacles) -> None:
        with self._lock:
            last = self._pace.last_frame
            if last is None or msg.stamp_s > last[0] + 1e-3:
                self._pace.frame(msg.stamp_s, time.monotonic())

    def _on_answer(self, msg: LocalObstacles) -> None:
        with self._lock:
            self._pace.answer(msg.stamp_s)

    def limit(self, wall_s: float) -> float | None:
        with self._lock:
            return self._pace.limit(wall_s)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="guia-emulated-pic", description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", required=True, help="device end of the pty pair")
    parser.add_argument("--baud", type=int, default=115200, help="line speed, bits/s")
    parser.add_argument(
        "--corrupt", type=float, default=0.0, help="per-byte corruption probability"
    )
    parser.add_argument("--drop", type=float, default=0.0, help="per-byte drop probability")
    parser.add_argument(
        "--duplicate", type=float, default=0.0, help="per-byte duplication probability"
    )
    parser.add_argument(
        "--delay-probability", type=float, default=0.0, help="per-write probability of a delay"
    )
    parser.add_argument("--delay-s", type=float, default=0.05, help="length of such a delay, s")
    parser.add_argument("--fault-seed", type=int, default=7, help="seed of the line faults")
    parser.add_argument(
        "--host-timeout-s", type=float, default=0.5, help="PIC watchdog: silence -> stop"
    )
    parser.add_argument(
        "--host-hold-s",
        type=float,
        default=2.0,
        help="host back within this: the setpoint queue held by the watchdog goes on",
    )
    parser.add_argument(
        "--odometry-period-s",
        type=float,
        default=0.05,
        help="period of the odometry, progress and ACK-state frames",
    )
    parser.add_argument(
        "--sensor-period-s-pic", type=float, default=0.1, help="obstacles frame period"
    )
    parser.add_argument(
        "--ranges-per-frame",
        type=int,
        default=4,
        help="raw ranges per RANGES frame (short frames get through a noisy line)",
    )
    parser.add_argument(
        "--acted-log", default="", help="write every command acted on, one per line"
    )
    parser.add_argument("--stats-file", default="", help="write statistics (JSON) here on exit")
    parser.add_argument(
        "--truth",
        type=parse_bool,
        nargs="?",
        const=True,
        default=False,
        help="join the mesh (flags below): publish clock, sim/true_pose, sim/stats, sim/world",
    )
    parser.add_argument(
        "--socat-link",
        default="",
        help="make the pty pair here: run socat with this host end and --port as the device end",
    )
    add_sim_args(parser)
    add_mesh_args(parser)
    return parser


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    try:
        faults = FaultConfig(
            args.corrupt, args.drop, args.duplicate, args.delay_probability, args.delay_s
        )
        world = build_world(args)
    except (ValueError, OSError) as exc:
        sys.exit(f"guia-emulated-pic: {exc}")
    params = FirmwareParams(
        odometry_period_s=args.odometry_period_s,
        sensor_period_s=args.sensor_period_s_pic,
        ranges_per_frame=args.ranges_per_frame,
        host_timeout_s=args.host_timeout_s,
        host_hold_s=args.host_hold_s,
    )
    firmware = PicFirmware(world, params)
    acted_log = open(args.acted_log, "w", encoding="utf-8") if args.acted_log else None
    firmware.record_acted = acted_log is not None
    rng = random.Random(args.fault_seed)
    truth = None
    if args.truth:
        node = Node("emulated_pic", args)
        truth = TruthCadence(
            Truth(node, world),
            clock_period_s=args.clock_period_s,
            pose_period_s=args.pose_period_s,
            world_period_s=args.sensor_period_s,
        )
        node.ready()
    pace = (
        MeshPace(truth.truth.node, args.pace_lead_s)
        if truth is not None and args.pace_lead_s > 0
        else None
    )
    rx_faults = FaultInjector(faults, random.Random(rng.random()))
    tx_faults = FaultInjector(faults, random.Random(rng.random()))
    socat = None
    if args.socat_link:
        try:
            socat = start_socat(args.socat_link, args.port)
        except OSError as exc:
            sys.exit(f"guia-emulated-pic: {exc}")
    try:
        port = serial.Serial(args.port, args.baud, timeout=0, write_timeout=0)
    except serial.SerialException as exc:
        sys.exit(f"guia-emulated-pic: cannot open {args.port}: {exc}")

    state = {"run": True, "silent": False, "reset": False}
    signal.signal(signal.SIGTERM, lambda *_: state.update(run=False))
    signal.signal(signal.SIGINT, lambda *_: state.update(run=False))
    signal.signal(signal.SIGUSR1, lambda *_: state.update(silent=not state["silent"]))
    signal.signal(signal.SIGUSR2, lambda *_: state.update(reset=True))

    tx_pacer = LinePacer(args.baud)
    outbox: deque[tuple[float, bytes]] = deque()
    pending = b""
    release_s = 0.0
    line_gone = False
    slowest_loop_s = 0.0
    slowed = 0
    previous = time.monotonic()
    clock = Pacer(speedup=args.speedup, paused=False, wall_s=previous, sim_s=0.0)
    now = 0.0  # sim seconds (wall seconds from the start at --speedup 1)
    resent_wall = previous  # when a scan was last sent again for the pace
    line_now = 0.0
    pace_holds, pace_held_s, was_held, previous_wall = 0, 0.0, False, previous
    while state["run"]:
        wall = time.monotonic()
        slowest_loop_s = max(slowest_loop_s, wall - previous)
        # The wire's own time: sim seconds that run on while the world is held for
        # the planner (the pace), or the scan it waits for would never get out.
        line_now += min(MAX_STEP_S, (wall - previous) * clock.speedup)
        previous = wall
        target = clock.target(wall)
        if target - now > MAX_STEP_S:
            slowed += 1
            target = now + MAX_STEP_S
            clock.rebase(wall, target)
        limit = pace.limit(wall) if pace is not None else None
        held = limit is not None and target > limit
        if truth is not None:
            truth.hold(held)
        if held:
            pace_held_s += wall - previous_wall
            pace_holds += int(not was_held)
        was_held, previous_wall = held, wall
        if held and limit is not None:
            # Held for the planner: go on from here at the speedup, owing nothing.
            target = max(now, limit)
            clock.rebase(wall, target)
            if wall - resent_wall >= PACE_RESEND_S:
                firmware.scan_now()  # the line may have lost the one waited for
                resent_wall = wall
        now = target
        if state["reset"]:
            state["reset"] = False
            firmware.reset()
        replies: list[bytes] = []
        try:
            # The host paces what it writes to the line rate (a pty has none), so
            # whatever is waiting is what the wire delivered by now.
            waiting = port.in_waiting
            data = port.read(waiting) if waiting else b""
        except (OSError, serial.SerialException):
            line_gone = True
            break
        if data and not state["silent"]:
            replies += firmware.receive(rx_faults.apply(data), now)
        replies += firmware.tick(now)
        if truth is not None:
            truth.publish(wall, clock.speedup)
        if acted_log is not None and firmware.acted:
            acted_log.writelines(repr(c) + "\n" for c in firmware.acted)
            firmware.acted.clear()
            acted_log.flush()
        if replies and not state["silent"]:
            release_s = max(release_s, now + tx_faults.hold_s())  # delays never reorder bytes
            outbox.append((release_s, tx_faults.apply(b"".join(replies))))
        while outbox and outbox[0][0] <= now:
            pending += outbox.popleft()[1]
        if pending:
            n = min(len(pending), tx_pacer.allow(line_now))
            if n:
                try:
                    written = port.write(pending[:n]) or 0
                except serial.SerialTimeoutException:
                    written = 0
                except (OSError, serial.SerialException):
                    line_gone = True
                    break
                tx_pacer.spend(written)
                pending = pending[written:]
        if pending:
            time.sleep(0.001)  # the line is the bottleneck: wait for its next bytes' time
            continue
        try:
            select.select([port.fileno()], [], [], 0.005)
        except (OSError, ValueError):
            line_gone = True
            break
    stats = {
        "line_gone": line_gone,
        "decoder": asdict(firmware.decoder.stats),
        "receiver": asdict(firmware.receiver.stats),
        "rx_faults": asdict(rx_faults.stats),
        "tx_faults": asdict(tx_faults.stats),
        "watchdog_stops": firmware.watchdog_stops,
        "resumed": firmware.resumed,
        "slowest_loop_s": round(slowest_loop_s, 4),
        "clock_slowed": slowed,
        "pace_holds": pace_holds,
        "pace_held_wall_s": round(pace_held_s, 3),
        "collisions": world.collisions,
    }
    if args.stats_file:
        Path(args.stats_file).write_text(json.dumps(stats), encoding="utf-8")
    if acted_log is not None:
        acted_log.close()
    port.close()
    if socat is not None:
        socat.terminate()
        socat.wait(5)
    if truth is not None:
        truth.truth.node.close()


if __name__ == "__main__":
    main()
