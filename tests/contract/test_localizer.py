"""The localizer binary on a real mesh: a probe serves the map and plays the
base (odometry that drifts from a true path, the range ring ray-cast against
the same map), and reads what the localizer publishes."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2 as L
from guia.map.v1 import map_pb2
from guia_mesh import EVENT, STREAM, keys
from guia_mesh.frames import Rigid

W, H, WALL = 6.0, 4.0, 0.1
# Two cases that break the room's symmetry.
BOXES = [[(1.5, 1.0), (2.3, 1.0), (2.3, 1.6), (1.5, 1.6)], [(4.0, 2.6), (4.4, 2.6), (4.4, 3.4)]]
RADIUS = 0.2
# (bearing, max range, cone width): the ring of the simulator (guia_wire.ring).
RING = [(2 * math.pi * i / 8, 2.0, 0.35) for i in range(8)] + [
    (2 * math.pi * (i + 0.5) / 8, 0.8, 0.05) for i in range(8)
]


def _segments() -> np.ndarray:
    inner = [(WALL, WALL), (W - WALL, WALL), (W - WALL, H - WALL), (WALL, H - WALL)]
    segs = []
    for poly in [inner, *BOXES]:
        for a, b in zip(poly, poly[1:] + poly[:1], strict=True):
            segs.append((*a, *b))
    return np.array(segs, dtype=float)


SEGMENTS = _segments()


def cast(x: float, y: float, angle: float) -> float:
    """Distance along the ray to the nearest segment (inf when none)."""
    d = np.array([math.cos(angle), math.sin(angle)])
    a, b = SEGMENTS[:, :2], SEGMENTS[:, 2:]
    e = b - a
    denom = d[0] * e[:, 1] - d[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = a - np.array([x, y])
        t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / denom
        u = (w[:, 0] * d[1] - w[:, 1] * d[0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t >= 0) & (u >= 0) & (u <= 1)
    return float(t[ok].min()) if ok.any() else math.inf


def scan(truth: Rigid, odom: Rigid, stamp: float) -> base_pb2.RangeScan:
    msg = base_pb2.RangeScan(stamp_s=stamp)
    msg.pose.CopyFrom(pose2d(odom, "odom", stamp))
    for i, (bearing, max_range, width) in enumerate(RING):
        angle = truth.yaw + bearing
        mx, my = truth.x + RADIUS * math.cos(angle), truth.y + RADIUS * math.sin(angle)
        # An echo comes from the nearest thing in the cone (three rays across it).
        r = min(cast(mx, my, angle + k * width / 2) for k in (-1, 0, 1))
        hit = r <= max_range
        msg.readings.add(
            sensor_index=i,
            range_m=r if hit else max_range,
            max_range_m=max_range,
            bearing_rad=bearing,
            beam_width_rad=width,
            hit=hit,
        )
    return msg


def pose2d(p: Rigid, frame: str, stamp: float) -> common_pb2.Pose2D:
    return common_pb2.Pose2D(x_m=p.x, y_m=p.y, yaw_rad=p.yaw, stamp_s=stamp, frame=frame)


class Base:
    """Drives a loop round the first case; the odometry turns 4 % too far."""

    WAYPOINTS = [(1.0, 0.5), (3.0, 0.5), (3.2, 2.2), (1.0, 2.3)]

    def __init__(self, probe) -> None:
        self.probe = probe
        self.truth = Rigid(1.0, 0.5, 0.0)
        self.odom = Rigid(1.0, 0.5, 0.0)
        self.moving = True
        self.running = True
        self.history: dict[float, Rigid] = {}  # stamp -> true pose
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        dt, k, t = 0.05, 1, 0.0
        while self.running:
            with self.lock:
                if self.moving:
                    tx, ty = self.WAYPOINTS[k]
                    heading = math.atan2(ty - self.truth.y, tx - self.truth.x)
                    turn = math.atan2(
                        math.sin(heading - self.truth.yaw), math.cos(heading - self.truth.yaw)
                    )
                    dyaw = max(-1.0 * dt, min(1.0 * dt, turn))
                    step = 0.4 * dt if abs(turn) < 0.3 else 0.0
                    move = Rigid(step, 0.0, dyaw)
                    self.truth = self.truth.compose(move)
                    self.odom = self.odom.compose(Rigid(step * 1.02, 0.0, dyaw * 1.04))
                    if math.dist((self.truth.x, self.truth.y), (tx, ty)) < 0.1:
                        k = (k + 1) % len(self.WAYPOINTS)
                truth, odom = self.truth, self.odom
            t = round(t + dt, 6)
            with self.lock:
                self.history[t] = truth
            self.probe.publish(keys.BASE_ODOM, pose2d(odom, "odom", t), qos=STREAM)
            self.probe.publish(keys.SENSORS_RANGE, scan(truth, odom, t), qos=STREAM)
            time.sleep(dt)

    def carry(self, to: Rigid) -> None:
        with self.lock:
            self.truth = to

    def close(self) -> None:
        self.running = False
        self.thread.join(1.0)


def serve_map(probe) -> None:
    def obstacles(_req):
        reply = map_pb2.ObstaclesReply()
        reply.info.width_m, reply.info.height_m, reply.info.wall_m = W, H, WALL
        for box in BOXES:
            o = reply.obstacles.add(kind=map_pb2.OBSTACLE_KIND_EXHIBIT)
            for x, y in box:
                o.polygon.points.add(x_m=x, y_m=y)
        # A glass case in the middle of the free space: not seen, not expected.
        glass = reply.obstacles.add(kind=map_pb2.OBSTACLE_KIND_EXHIBIT, glass=True)
        for x, y in [(2.8, 3.0), (3.2, 3.0), (3.2, 3.3), (2.8, 3.3)]:
            glass.polygon.points.add(x_m=x, y_m=y)
        return reply

    probe.queryable(keys.MAP_OBSTACLES, map_pb2.ObstaclesRequest, map_pb2.ObstaclesReply, obstacles)


def error(msg: L.LocalizedPose, base: Base) -> float:
    """Published against true position at the pose's own stamp."""
    with base.lock:
        truth = base.history[round(msg.stamp_s, 6)]
    return math.hypot(msg.pose.x_m - truth.x, msg.pose.y_m - truth.y)


@pytest.fixture
def localizer(service, probe):
    serve_map(probe)

    def start(*flags: str):
        poses = probe.collect(keys.LOCALIZER_POSE, L.LocalizedPose)
        states = probe.collect(keys.LOCALIZER_STATE, L.LocalizerState)
        incidents = probe.collect(keys.INCIDENTS, common_pb2.Incident)
        service("guia-localizer", "--seed=3", *flags)
        base = Base(probe)
        return base, poses, states, incidents

    return start


def test_tracks_a_drifting_odometry_against_the_map(localizer, probe):
    base, poses, states, _ = localizer()
    try:
        time.sleep(20.0)  # about a lap: the odometry is off by then
        last = poses.messages[-1]
        with base.lock:
            odom, truth = base.odom, base.truth
        assert math.hypot(odom.x - truth.x, odom.y - truth.y) > 0.2, "the odometry drifted"
        assert last.pose.frame == "map" and last.odom.frame == "odom"
        assert abs(last.odom.x_m - odom.x) < 0.1 and len(last.covariance) == 9
        assert last.mode == L.LOCALIZER_MODE_TRACKING
        late = [error(m, base) for m in poses.messages[-20:]]
        assert max(late) < 0.15, late
        state = states.wait(lambda s: s.particles > 0 and s.used_beams > 0, timeout_s=3.0)
        assert state.mode == L.LOCALIZER_MODE_TRACKING and 0 <= state.match <= 1
    finally:
        base.close()


def test_set_pose_global_localization_and_bad_requests(localizer, probe):
    base, poses, states, incidents = localizer()
    try:
        time.sleep(1.0)
        with base.lock:
            base.moving = False
            truth = base.truth
        init = L.Initialize(source="test")
        init.pose.CopyFrom(pose2d(Rigid(truth.x, truth.y, truth.yaw), "map", 0.0))
        probe.publish(keys.LOCALIZER_INITIALIZE, init)
        assert incidents.wait(lambda i: i.kind == "pose_set", timeout_s=3.0).source == "localizer"
        probe.publish(keys.LOCALIZER_INITIALIZE, L.Initialize(source="test"))
        refused = incidents.wait(lambda i: i.kind == "localizer_refused", timeout_s=3.0)
        assert "neither a pose nor global" in refused.detail
        wrong = L.Initialize(source="test")
        wrong.pose.CopyFrom(pose2d(Rigid(1, 1, 0), "odom", 0.0))
        probe.publish(keys.LOCALIZER_INITIALIZE, wrong)
        refused = incidents.wait(lambda i: 'must be "map"' in i.detail, timeout_s=3.0)
        probe.publish(keys.LOCALIZER_INITIALIZE, L.Initialize(source="test", **{"global": True}))
        reloc = states.wait(lambda s: s.mode == L.LOCALIZER_MODE_RELOCALIZING, timeout_s=3.0)
        assert "global localization asked by test" in reloc.reason
        assert incidents.wait(lambda i: i.kind == "relocalizing", timeout_s=3.0)
        lost = poses.wait(lambda m: m.mode == L.LOCALIZER_MODE_RELOCALIZING, timeout_s=3.0)
        assert lost.pose.frame == "map"
        # A scan in the wrong frame is dropped, and the service goes on.
        bad = scan(truth, truth, 0.0)
        bad.pose.frame = "map"
        probe.publish(keys.SENSORS_RANGE, bad, qos=EVENT)
        n = len(poses.messages)
        time.sleep(0.5)
        assert len(poses.messages) > n
    finally:
        base.close()


def test_odometry_method_is_the_seed_s_way(localizer, probe):
    base, poses, states, incidents = localizer("--method=odometry")
    try:
        first = poses.wait(timeout_s=5.0)
        assert first.mode == L.LOCALIZER_MODE_ODOMETRY
        time.sleep(1.0)
        init = L.Initialize(source="test")
        init.pose.CopyFrom(pose2d(Rigid(5.0, 3.0, 1.0), "map", 0.0))
        probe.publish(keys.LOCALIZER_INITIALIZE, init)
        moved = poses.wait(lambda m: abs(m.pose.x_m - 5.0) < 0.5, timeout_s=3.0)
        t = Rigid(moved.pose.x_m, moved.pose.y_m, moved.pose.yaw_rad).compose(
            Rigid(moved.odom.x_m, moved.odom.y_m, moved.odom.yaw_rad).inverse()
        )
        assert abs(t.apply(moved.odom.x_m, moved.odom.y_m)[0] - moved.pose.x_m) < 1e-9
        probe.publish(keys.LOCALIZER_INITIALIZE, L.Initialize(source="test", **{"global": True}))
        refused = incidents.wait(lambda i: i.kind == "localizer_refused", timeout_s=3.0)
        assert "--method odometry" in refused.detail
        assert states.messages[-1].mode == L.LOCALIZER_MODE_ODOMETRY
    finally:
        base.close()


def test_waits_for_the_map_and_says_so(service, probe, tmp_path):
    svc = service("guia-localizer", "--map-wait-s=1.0", wait_alive=False)
    svc.proc.wait(15.0)
    assert svc.proc.returncode not in (0, None)
    assert "no usable map from map/obstacles in 1 s" in svc.log_text()
