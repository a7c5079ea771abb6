"""Ground truth from the emulated PIC's world, for scoring runs through the bridge.

With `--truth`, `guia-emulated-pic` joins the mesh and publishes what the
simulator publishes besides the base's own keys: `clock` (real time, rate 1:
the PIC is hardware), `sim/true_pose`, `sim/stats`, `sim/world` and
`collision` incidents. The base keys themselves (`base/*`, `sensors/*`) come
only from the bridge, through the serial line, so a scenario run this way
exercises the real path while being judged on the same numbers as one in
`deploy/sim`.
"""

from __future__ import annotations

import math

import guia_sim.convert as convert
from guia.common.v1 import common_pb2
from guia.sim.v1 import sim_pb2
from guia_mesh import STREAM, Node
from guia_sim.world import World

ERROR_COLLISION = 705


class GroundTruth:
    def __init__(self, node: Node, world: World) -> None:
        self.node = node
        self.world = world
        self._clock = node.publisher("clock", common_pb2.Clock, STREAM)
        self._true = node.publisher("sim/true_pose", common_pb2.Pose2D, STREAM)
        self._stats = node.publisher("sim/stats", sim_pb2.SimStats, STREAM)
        self._world = node.publisher("sim/world", sim_pb2.World, STREAM)
        self._seq = 0
        self._next = {"clock": 0.0, "pose": 0.0, "stats": 0.0, "world": 0.0}
        self._world_version = -1
        node.ready()

    def publish(self, wall_s: float) -> None:
        """Call every loop of the PIC; publishes what is due."""
        w, t = self.world, self.world.time_s
        for hit in w.drain_collisions():
            self.node.incident(
                "collision",
                f"robot hit a {hit.what} at ({hit.x_m:.2f}, {hit.y_m:.2f})",
                severity=common_pb2.SEVERITY_ERROR,
                where=(hit.x_m, hit.y_m),
                code=ERROR_COLLISION,
            )
            self._next["stats"] = 0.0
        if wall_s >= self._next["clock"]:
            self._next["clock"] = wall_s + 0.05
            self._seq += 1
            self._clock.put(common_pb2.Clock(sim_time_s=t, rate=1.0, paused=False, seq=self._seq))
        if wall_s >= self._next["pose"]:
            self._next["pose"] = wall_s + 0.1
            self._true.put(convert.pose_to_proto(w.true_pose, t))
        if wall_s >= self._next["stats"]:
            self._next["stats"] = wall_s + 0.5
            clearance = w.min_clearance_m if math.isfinite(w.min_clearance_m) else 0.0
            self._stats.put(
                sim_pb2.SimStats(
                    collisions=w.collisions,
                    min_clearance_m=clearance,
                    distance_m=w.robot.distance_m,
                    stamp_s=t,
                    charges=w.battery.charges,
                )
            )
        if wall_s >= self._next["world"] and w.crowd.version != self._world_version:
            self._next["world"] = wall_s + 0.1
            self._world_version = w.crowd.version
            self._world.put(convert.world_to_proto(w.crowd.active(), t))
