"""Benchmark of the viewer bridge: CPU and bytes per second of robot time.

Feeds the bridge (`guia_viewer.bridge.Bridge`, messages -> Rerun archetypes ->
an .rrd file) the traffic of a busy simulated tour: the localized pose (with
its covariance and the drifting odometry pose it belongs to), true pose, a
16-sensor range scan and sensed obstacles (in odom) at 10 Hz, 300 particles
at 5 Hz, the localizer's state at 1 Hz, local path and followed part at
10 Hz, a 60 x 60 local grid at 5 Hz, visitors at 10 Hz, battery and sim
stats at 1 Hz, a setpoint batch (in odom) at 2 Hz. Time is virtual (the throttle's
clock advances with the robot's), so the run takes CPU time only.

Baseline, measured in the same run: every sample drawn (all rates 0). Ours:
the default per-stream rates of deploy/sim.toml. Figures: share of one core
per second of robot time, and bytes per second written (what a viewer across
the wifi would receive). Goals: < 5 % of a core and < 150 kB/s at the
default rates (the seed's non-functional bar: "busiest: a small fraction of
one core"; a 2006-era wifi link carries a few hundred kB/s).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import rerun as rr
from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia_mesh import keys
from guia_viewer.bridge import DEFAULT_RATES_HZ, Bridge

GOAL_PERCENT = 5.0
GOAL_KB_S = 150.0


def pt(x: float, y: float) -> common_pb2.Point2:
    return common_pb2.Point2(x_m=x, y_m=y)


def traffic(seconds: float) -> list[tuple[float, str, Any]]:
    """(time, key, message) of `seconds` of a busy tour, in time order."""
    out: list[tuple[float, str, Any]] = []
    grid = map_pb2.Grid(cell_m=0.1, width=60, height=60, cells=bytes([1]) * 3600)
    steps = int(seconds * 10)
    for i in range(steps):
        t = i / 10
        x, y, yaw = 1.0 + 0.03 * i, 2.0 + math.sin(t), 0.1 * t
        pose = common_pb2.Pose2D(x_m=x, y_m=y, yaw_rad=yaw, stamp_s=t, frame="map")
        # The odometry drifts 1 mm per step from the map pose.
        odom = common_pb2.Pose2D(x_m=x - 0.001 * i, y_m=y, yaw_rad=yaw, stamp_s=t, frame="odom")
        localized = localizer_pb2.LocalizedPose(
            pose=pose, odom=odom, mode=localizer_pb2.LOCALIZER_MODE_TRACKING, stamp_s=t,
            covariance=[0.01, 0.001, 0.0, 0.001, 0.02, 0.0, 0.0, 0.0, 0.005],
        )  # fmt: skip
        out.append((t, keys.LOCALIZER_POSE, localized))
        out.append((t, keys.SIM_TRUE_POSE, common_pb2.Pose2D(x_m=x + 0.01, y_m=y, stamp_s=t)))
        if i % 2 == 0:
            out.append((t, keys.LOCALIZER_PARTICLES, localizer_pb2.Particles(
                x_m=[x + 0.01 * math.cos(k) for k in range(300)],
                y_m=[y + 0.01 * math.sin(k) for k in range(300)],
                yaw_rad=[yaw] * 300, weight=[1.0 / (1 + k % 7) for k in range(300)], stamp_s=t,
            )))  # fmt: skip
        if i % 10 == 0:
            out.append((t, keys.LOCALIZER_STATE, localizer_pb2.LocalizerState(
                mode=localizer_pb2.LOCALIZER_MODE_TRACKING, reason="converged", particles=300,
                match=0.7 + 0.01 * (i % 20), used_beams=14, skipped_beams=2, stamp_s=t,
            )))  # fmt: skip
        scan = base_pb2.RangeScan(pose=odom, stamp_s=t)
        for k in range(16):
            scan.readings.add(sensor_index=k, bearing_rad=k * math.pi / 8, range_m=1.0,
                              max_range_m=2.0, hit=k % 2 == 0)  # fmt: skip
        out.append((t, keys.SENSORS_RANGE, scan))
        obstacles = base_pb2.SensedObstacles(stamp_s=t, frame="odom", robot_pose=odom)
        for k in range(8):
            obstacles.obstacles.add(center=pt(x + math.cos(k), y + math.sin(k)), radius_m=0.1)
        out.append((t, keys.SENSORS_OBSTACLES, obstacles))
        line = nav_pb2.Polyline(points=[pt(x + 0.4 * k, y) for k in range(8)], stamp_s=t)
        out.append((t, keys.LOCAL_PLANNER_PATH, line))
        out.append((t, keys.LOCAL_PLANNER_FOLLOWED, line))
        visitors = sim_pb2.World(stamp_s=t)
        for k in range(10):
            visitors.visitors.add(id=k, position=pt(k, 1.0), radius_m=0.25, kind="visitor")
        out.append((t, keys.SIM_WORLD, visitors))
        if i % 2 == 0:
            grid.stamp_s = t
            out.append((t, keys.LOCAL_PLANNER_GRID, map_pb2.Grid(**{
                f.name: getattr(grid, f.name) for f in grid.DESCRIPTOR.fields})))  # fmt: skip
        if i % 5 == 0:
            batch = base_pb2.SetpointBatch(batch_id=i, stamp_s=t, frame="odom")
            for k in range(10):
                batch.setpoints.add(point=pt(x + 0.4 * k, y), max_speed_m_s=0.3)
            out.append((t, keys.BASE_SETPOINTS, batch))
        if i % 10 == 0:
            out.append((t, keys.BASE_BATTERY, base_pb2.Battery(fraction=0.9, stamp_s=t)))
            out.append((t, keys.SIM_STATS, sim_pb2.SimStats(min_clearance_m=0.3, stamp_s=t)))
    return out


def measure(rates: dict[str, float], seconds: float, folder: Path, name: str) -> dict[str, float]:
    path = folder / f"{name}.rrd"
    rec = rr.RecordingStream("guia-bench", recording_id=name)
    rec.set_sinks(rr.FileSink(str(path)))
    clock = {"t": 0.0}
    bridge = Bridge(rec, robot_radius_m=0.2, sensor_radius_m=2.0, rates_hz=rates,
                    now_mesh_s=lambda: clock["t"], now_wall_s=lambda: clock["t"])  # fmt: skip
    samples = traffic(seconds)
    c0 = time.process_time()
    for t, key, msg in samples:
        clock["t"] = t
        bridge.handle(key, msg)
        bridge.tick()
    rec.flush()
    rec.disconnect()
    cpu = time.process_time() - c0
    return {
        "samples": len(samples),
        "drawn": sum(bridge.logged.values()),
        "percent": 100 * cpu / seconds,
        "kb_s": path.stat().st_size / 1000 / seconds,
    }


def _seconds(args: Any) -> float:
    """`--seconds S` from the dispatcher's leftover argv (a list) or a namespace."""
    if isinstance(args, list):
        parser = argparse.ArgumentParser(prog="just bench viewer")
        parser.add_argument("--seconds", type=float, default=60.0, help="robot time simulated")
        return float(parser.parse_known_args(args)[0].seconds)
    return float(getattr(args, "seconds", None) or 60.0)


def run(args: Any) -> dict[str, Any]:
    seconds = _seconds(args)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        base = measure({}, seconds, folder, "baseline")
        ours = measure(dict(DEFAULT_RATES_HZ), seconds, folder, "ours")
    print(f"viewer bridge, {seconds:.0f} s of a busy simulated tour ({base['samples']} messages)")
    print(f"{'rates':<36}{'drawn':>8}{'% of core':>11}{'kB/s':>9}")
    print(f"{'every sample (baseline)':<36}{base['drawn']:>8}{base['percent']:>11.2f}"
          f"{base['kb_s']:>9.1f}")  # fmt: skip
    print(f"{'deploy/sim.toml defaults (ours)':<36}{ours['drawn']:>8}{ours['percent']:>11.2f}"
          f"{ours['kb_s']:>9.1f}")  # fmt: skip
    cpu_ratio = base["percent"] / ours["percent"] if ours["percent"] > 0 else float("inf")
    kb_ratio = base["kb_s"] / ours["kb_s"] if ours["kb_s"] > 0 else float("inf")
    ok = ours["percent"] < GOAL_PERCENT and ours["kb_s"] < GOAL_KB_S
    print(f"baseline / ours: CPU {cpu_ratio:.1f}x, bytes {kb_ratio:.1f}x; goals < "
          f"{GOAL_PERCENT:.0f} % of a core and < {GOAL_KB_S:.0f} kB/s: "
          f"{'ok' if ok else 'ABOVE GOAL'}")  # fmt: skip
    return {
        "cpu_percent_of_core": round(ours["percent"], 3),
        "kb_per_s": round(ours["kb_s"], 2),
        "baseline_cpu_percent_of_core": round(base["percent"], 3),
        "baseline_kb_per_s": round(base["kb_s"], 2),
        "cpu_ratio": round(cpu_ratio, 2),
        "bytes_ratio": round(kb_ratio, 2),
        "goal_percent": GOAL_PERCENT,
        "goal_kb_per_s": GOAL_KB_S,
    }


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(sys.argv[1:])))
