"""`--trace-localization FILE`: what the localizer sees during a run, for its
benchmark and tests to replay (`just bench localizer`, `--replay`).

One JSON object a line. The first: the map as the range ring sees it (glass
left out) and the start pose. Then, per range scan: the sim time, the base's
odometry pose the scan was taken at, the simulator's true pose of the same
moment, and the beams as `[bearing, mount, range, max_range, hit]`.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import IO, Any

from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.map.v1 import map_pb2
from guia_mesh import STREAM, Node, keys


def map_header(reply: map_pb2.ObstaclesReply, initial: tuple[float, float, float]) -> dict:
    polygons = [
        [[p.x_m, p.y_m] for p in o.polygon.points]
        for o in reply.obstacles
        if o.kind != map_pb2.OBSTACLE_KIND_LOCAL and not o.glass
    ]
    return {
        "map": {
            "width_m": reply.info.width_m,
            "height_m": reply.info.height_m,
            "wall_m": reply.info.wall_m,
            "polygons": polygons,
        },
        "initial": list(initial),
    }


class LocalizationTrace:
    """Writes the trace while the run goes; `close()` ends it."""

    def __init__(self, node: Node, path: Path, robot_radius_m: float) -> None:
        self.path = path
        self.robot_radius_m = robot_radius_m
        self._lock = threading.Lock()
        self._file: IO[str] | None = None
        self._truth: tuple[float, float, float] | None = None
        self.lines = 0
        node.asks(keys.MAP_OBSTACLES, map_pb2.ObstaclesRequest, map_pb2.ObstaclesReply)
        node.subscribe(keys.SIM_TRUE_POSE, common_pb2.Pose2D, self._on_truth, qos=STREAM)
        node.subscribe(keys.SENSORS_RANGE, base_pb2.RangeScan, self._on_scan, qos=STREAM)

    def start(self, header: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._lock:
            self._file = self.path.open("w", encoding="utf-8")
            self._file.write(json.dumps(header) + "\n")

    def _on_truth(self, msg: common_pb2.Pose2D) -> None:
        with self._lock:
            self._truth = (msg.x_m, msg.y_m, msg.yaw_rad)

    def _on_scan(self, msg: base_pb2.RangeScan) -> None:
        with self._lock:
            if self._file is None or self._truth is None:
                return
            beams = [
                [
                    round(r.bearing_rad, 5),
                    self.robot_radius_m,
                    round(r.range_m if r.hit else r.max_range_m, 4),
                    r.max_range_m,
                    int(r.hit),
                ]
                for r in msg.readings
            ]
            p = msg.pose
            line = {
                "t": round(msg.stamp_s, 4),
                "odom": [round(p.x_m, 5), round(p.y_m, 5), round(p.yaw_rad, 5)],
                "truth": [round(v, 5) for v in self._truth],
                "beams": beams,
            }
            self._file.write(json.dumps(line, separators=(",", ":")) + "\n")
            self.lines += 1

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
