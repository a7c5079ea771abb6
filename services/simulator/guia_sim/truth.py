"""The ground truth a run is judged on: what only a simulated world knows.

`clock` (its sim time), `sim/true_pose`, `sim/stats`, `sim/world` and the
`collision` incidents. One publisher for both worlds that carry it: the
simulator's (`service.py`, on its own cadence) and the emulated PIC's (with
`--truth`, on `TruthCadence`'s periods), so a scenario run through the
serial line is judged on the same messages as one in `deploy/sim`. The base
keys (`base/*`, `sensors/*`) are not here: the simulator publishes them
itself, the emulated PIC's go through the line and the bridge.
"""

from __future__ import annotations

import math

from guia.common.v1 import common_pb2
from guia.sim.v1 import sim_pb2
from guia_mesh import EVENT, STREAM, Node, keys

from . import convert
from .world import World

# Error codes (simulator range 800-899).
ERR_COLLISION = 820
# The emulated PIC's sim/stats period (the simulator sends them on change and
# with its slow republish).
STATS_PERIOD_S = 0.5


class Truth:
    """Publishers of the ground truth, and the messages built from `world`."""

    def __init__(self, node: Node, world: World) -> None:
        self.node = node
        self.world = world
        self.log = node.log
        self._clock_seq = 0
        self._incident_seq = 0
        self.world_version = -1  # crowd version last published on sim/world
        pub = node.publisher
        self.pub_clock = pub(keys.CLOCK, common_pb2.Clock, STREAM)
        self.pub_true = pub(keys.SIM_TRUE_POSE, common_pb2.Pose2D, STREAM)
        self.pub_world = pub(keys.SIM_WORLD, sim_pb2.World, STREAM)
        self.pub_stats = pub(keys.SIM_STATS, sim_pb2.SimStats, STREAM)
        self.pub_incident = pub(keys.INCIDENTS, common_pb2.Incident, EVENT)

    def clock(self, *, rate: float, paused: bool) -> common_pb2.Clock:
        self._clock_seq += 1
        msg = common_pb2.Clock(
            sim_time_s=self.world.time_s, rate=rate, paused=paused, seq=self._clock_seq
        )
        self.pub_clock.put(msg)
        return msg

    def true_pose(self) -> None:
        self.pub_true.put(convert.pose_to_proto(self.world.true_pose, self.world.time_s, "map"))

    def stats(self) -> None:
        w = self.world
        self.pub_stats.put(
            sim_pb2.SimStats(
                collisions=w.collisions,
                min_clearance_m=w.min_clearance_m if math.isfinite(w.min_clearance_m) else 0.0,
                distance_m=w.robot.distance_m,
                stamp_s=w.time_s,
                charges=w.battery.charges,
            )
        )

    @property
    def world_changed(self) -> bool:
        return self.world.crowd.version != self.world_version

    def crowd(self) -> None:
        self.world_version = self.world.crowd.version
        self.pub_world.put(convert.world_to_proto(self.world.crowd.active(), self.world.time_s))

    def collisions(self) -> int:
        """An incident for each collision since the last call; how many there were."""
        hits = self.world.drain_collisions()
        for hit in hits:
            self.incident(
                "collision",
                f"robot hit a {hit.what} at ({hit.x_m:.2f}, {hit.y_m:.2f}), "
                f"heading {hit.yaw_rad:.2f} rad at {hit.speed_m_s:.2f} m/s",
                where=(hit.x_m, hit.y_m),
                severity=common_pb2.SEVERITY_ERROR,
                code=ERR_COLLISION,
            )
        return len(hits)

    def incident(self, kind: str, detail: str, *, where=None, severity: int, code: int) -> None:
        self._incident_seq += 1
        msg = common_pb2.Incident(
            kind=kind,
            detail=detail,
            source=self.node.name,
            stamp_s=self.world.time_s,
            severity=severity,  # type: ignore[arg-type]
            seq=self._incident_seq,
            error=common_pb2.Error(code=code, reason=detail),
        )
        if where is not None:
            msg.where.x_m, msg.where.y_m = where
        self.log.warning("incident", kind=kind, detail=detail)
        self.pub_incident.put(msg)


class TruthCadence:
    """The ground truth on periods, for a loop that steps a world of its own (the
    emulated PIC): the clock every `clock_period_s` of wall time, the rest on
    sim-time periods, as the simulator does."""

    def __init__(
        self,
        truth: Truth,
        *,
        clock_period_s: float = 0.05,
        pose_period_s: float = 0.1,
        world_period_s: float = 0.1,
    ) -> None:
        self.truth = truth
        self.periods = {
            keys.CLOCK: clock_period_s,
            "pose": pose_period_s,
            "stats": STATS_PERIOD_S,
            "world": world_period_s,
        }
        self._next = {keys.CLOCK: 0.0, "pose": 0.0, "stats": 0.0, "world": 0.0}
        self._last_clock: tuple[float, float] | None = None  # (wall, sim) of the last one
        self._held = False  # sim time held for the planner (the pace)

    def _rate(self, wall_s: float, t: float, speedup: float) -> float:
        """The speedup, or the pace actually kept since the last clock when well under it
        (followers extrapolate at this rate: a busy machine must not run them ahead)."""
        last, self._last_clock = self._last_clock, (wall_s, t)
        if self._held:
            return 0.0  # followers stop where the world stopped
        if last is None or wall_s <= last[0]:
            return speedup
        kept = (t - last[1]) / (wall_s - last[0])
        return kept if kept < 0.9 * speedup else speedup

    def hold(self, held: bool) -> None:
        """Sim time is held for the planner (or runs again): the clock says so at
        once, so the bridge, stamping the scans it forwards on the mesh clock,
        stamps them where the world is and their answers let it go on."""
        if held != self._held:
            self._held = held
            self._next[keys.CLOCK] = 0.0
            if not held:
                self._last_clock = None  # released: at the speedup again at once

    def publish(self, wall_s: float, speedup: float = 1.0) -> None:
        """Call every loop (wall seconds, the sim speedup); publishes what is due."""
        truth, t = self.truth, self.truth.world.time_s
        if truth.collisions():
            self._next["stats"] = 0.0
        if wall_s >= self._next[keys.CLOCK]:
            self._next[keys.CLOCK] = wall_s + self.periods[keys.CLOCK]
            truth.clock(rate=self._rate(wall_s, t, speedup), paused=False)
        if t >= self._next["pose"]:
            self._next["pose"] = t + self.periods["pose"]
            truth.true_pose()
        if t >= self._next["stats"]:
            self._next["stats"] = t + self.periods["stats"]
            truth.stats()
        if t >= self._next["world"] and truth.world_changed:
            self._next["world"] = t + self.periods["world"]
            truth.crowd()
