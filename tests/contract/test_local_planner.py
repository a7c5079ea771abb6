"""guia-local-planner as a black box: the probe plays the base (pose, progress,
a robot that drives through the setpoints), the sensors, the brain, the map
service (`map/safety`, `map/grid`) and the global planner (`global_planner/plan`)."""

from __future__ import annotations

import math
import threading
import time

import pytest
from guia.base.v1 import base_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia_mesh import STREAM
from guia_mesh.frames import Rigid
from guia_testing.messages import localized

ROBOT_RADIUS = 0.20
SAFETY = 0.60
S = nav_pb2  # states and messages


class Base:
    """A base and its localizer on the probe: drives in its odometry frame; publishes
    `base/progress` and, as the localizer would, `localizer/pose` at 20 Hz (its map
    pose is `map_from_odom` of the odometry pose, the identity by default); when
    `speed_m_s` > 0, drives through the setpoints it receives, in order."""

    def __init__(
        self, probe, x: float, y: float, *, speed_m_s: float = 0.0, map_from_odom=None
    ) -> None:
        self.probe = probe
        self.x, self.y = x, y
        self.map_from_odom = map_from_odom or Rigid()
        self.mode = "tracking"
        self.speed = speed_m_s
        self.queue: list[tuple[int, int, float, float]] = []
        self.batches: list[base_pb2.SetpointBatch] = []
        self.stops: list[base_pb2.StopCommand] = []
        self.last_batch_id = 0
        self.lock = threading.Lock()
        self.running = True
        probe.node.subscribe("base/setpoints", base_pb2.SetpointBatch, self._on_batch)
        probe.node.subscribe("base/stop", base_pb2.StopCommand, self._on_stop)
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _on_batch(self, batch: base_pb2.SetpointBatch) -> None:
        with self.lock:
            self.batches.append(batch)
            self.last_batch_id = batch.batch_id
            if batch.replace:
                self.queue.clear()
            for i, sp in enumerate(batch.setpoints):
                self.queue.append((batch.batch_id, i, sp.point.x_m, sp.point.y_m))

    def _on_stop(self, stop: base_pb2.StopCommand) -> None:
        with self.lock:
            self.stops.append(stop)
            self.queue.clear()

    def _loop(self) -> None:
        dt = 0.05
        while self.running:
            with self.lock:
                step = self.speed * dt
                while step > 0 and self.queue:
                    _, _, tx, ty = self.queue[0]
                    d = math.hypot(tx - self.x, ty - self.y)
                    if d <= step:
                        self.x, self.y = tx, ty
                        self.queue.pop(0)
                        step -= d
                    else:
                        self.x += (tx - self.x) * step / d
                        self.y += (ty - self.y) * step / d
                        step = 0
                progress = base_pb2.SetpointProgress(remaining=len(self.queue), idle=not self.queue)
                if self.queue:
                    progress.batch_id, progress.next_index = self.queue[0][0], self.queue[0][1]
                else:  # as the simulator: idle on the last batch received
                    progress.batch_id = self.last_batch_id
                mx, my = self.map_from_odom.apply(self.x, self.y)
                pose = localized(
                    mx, my, self.map_from_odom.yaw, odom=(self.x, self.y, 0.0), mode=self.mode
                )
            self.probe.publish("localizer/pose", pose, qos=STREAM, wait_matching_s=0.0)
            self.probe.publish("base/progress", progress, qos=STREAM, wait_matching_s=0.0)
            time.sleep(dt)

    def close(self) -> None:
        self.running = False
        self.thread.join(1.0)


@pytest.fixture
def planner(service, probe):
    status = probe.collect("local_planner/status", S.LocalStatus)
    svc = service("guia-local-planner", "--cycle-s=0.05")
    return svc, status


def goal(gid: int, waypoints, *, use_sensors: bool = True) -> S.NavGoal:
    msg = S.NavGoal(goal_id=gid, use_sensors=use_sensors)
    for x, y in waypoints:
        msg.path.waypoints.add(x_m=x, y_m=y)
    msg.goal.x_m, msg.goal.y_m = waypoints[-1]
    return msg


def obstacles(*discs) -> base_pb2.SensedObstacles:
    msg = base_pb2.SensedObstacles(sensor_range_m=2.0, frame="odom")
    for x, y, r in discs:
        o = msg.obstacles.add(radius_m=r)
        o.center.x_m, o.center.y_m = x, y
    return msg


def points(batch: base_pb2.SetpointBatch) -> list[tuple[float, float]]:
    return [(sp.point.x_m, sp.point.y_m) for sp in batch.setpoints]


def test_follows_a_path_in_spaced_batches_and_arrives(planner, probe):
    _, status = planner
    base = Base(probe, 1.0, 1.0, speed_m_s=2.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    followed = probe.collect("local_planner/followed", S.Polyline)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(1, [(1.0, 1.0), (4.0, 1.0), (4.0, 3.0)]))
        first = batches.wait(timeout_s=5.0)
        assert first.replace and first.frame == "odom"
        assert all(abs(y - 1.0) < 1e-9 and 1.0 < x <= 2.5 + 1e-9 for x, y in points(first))
        arrived = status.wait(lambda s: s.state == S.LOCAL_STATE_ARRIVED, timeout_s=15.0)
        assert arrived.goal_id == 1
        sent = [p for b in batches.messages for p in points(b)]
        assert (4.0, 1.0) in sent and sent[-1] == (4.0, 3.0)
        prev = (1.0, 1.0)
        for p in sent:
            assert math.dist(prev, p) <= 0.4 + 1e-9
            prev = p
        assert all(sp.max_speed_m_s > 0 for b in batches.messages for sp in b.setpoints)
        assert followed.wait(lambda m: len(m.points) > 10, timeout_s=2.0)
    finally:
        base.close()


def test_drives_the_map_way_in_the_odometry_frame_and_stops_when_lost(planner, probe):
    """The base's odometry is off the map by (0.4, -0.3) m and 0.1 rad: setpoints go
    down in its frame, sensed obstacles come up through the same transform, and
    a robot the localizer lost is stopped."""
    _, status = planner
    t = Rigid(0.4, -0.3, 0.1)
    odom_start = t.inverse().apply(1.0, 1.0)
    base = Base(probe, *odom_start, speed_m_s=1.0, map_from_odom=t)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        # An obstacle seen in odom that is, on the map, on the line y = 1.
        seen = base_pb2.SensedObstacles(sensor_range_m=2.0, frame="odom")
        o = seen.obstacles.add(radius_m=0.15)
        o.center.x_m, o.center.y_m = t.inverse().apply(2.4, 1.0)
        probe.publish("sensors/obstacles", seen, qos=STREAM)
        probe.publish("local_planner/goal", goal(5, [(1.0, 1.0), (6.0, 1.0)]))
        first = batches.wait(timeout_s=5.0)
        assert first.frame == "odom"
        on_map = [t.apply(x, y) for x, y in points(first)]
        assert math.dist(on_map[0], (1.0, 1.0)) <= 0.4 + 1e-6, on_map
        assert any(abs(y - 1.0) > 0.3 for _, y in on_map), "round the obstacle, on the map"
        assert all(math.dist(p, (2.4, 1.0)) >= ROBOT_RADIUS + 0.15 for p in on_map)
        time.sleep(0.5)
        with base.lock:
            base.mode = "lost"
        stopped = status.wait(lambda s: s.state == S.LOCAL_STATE_STOPPED, timeout_s=5.0)
        assert "localization lost" in stopped.detail
        assert any("localization lost" in s.reason for s in base.stops)
        sent = len(batches.messages)
        time.sleep(0.5)
        assert len(batches.messages) == sent, "nothing more goes down while lost"
    finally:
        base.close()


def test_obstacle_appearing_on_the_path_gives_setpoints_round_it(planner, probe):
    _, status = planner
    base = Base(probe, 1.0, 1.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    local_path = probe.collect("local_planner/path", S.Polyline)
    kept = probe.collect("map/local_obstacles", map_pb2.LocalObstacles)
    grid = probe.collect("local_planner/grid", map_pb2.Grid)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(2, [(1.0, 1.0), (6.0, 1.0)]))
        batches.wait(timeout_s=5.0)
        n = len(batches)
        probe.publish("sensors/obstacles", obstacles((2.3, 1.0, 0.15)), qos=STREAM)
        dodge = batches.wait(lambda b: b.replace, timeout_s=10.0, after=n)
        clearance = ROBOT_RADIUS + SAFETY + 0.15
        assert all(math.dist(p, (2.3, 1.0)) >= clearance - 0.03 for p in points(dodge)), points(
            dodge
        )
        assert any(abs(y - 1.0) > 0.3 for _, y in points(dodge)), "it goes round"
        dodging = status.wait(lambda s: s.state == S.LOCAL_STATE_DODGING, timeout_s=2.0)
        assert "(2.30, 1.00)" in dodging.detail or dodging.local_replans >= 1
        red = local_path.wait(timeout_s=2.0)
        assert red.points[0].x_m == pytest.approx(1.0, abs=0.01)
        assert math.hypot(red.points[-1].x_m - 1.0, red.points[-1].y_m - 1.0) > 2.0, "rejoins ahead"
        got = kept.wait(timeout_s=2.0)
        assert got.obstacles[0].center.x_m == pytest.approx(2.3)
        # Slower near the obstacle than far from it.
        speeds = [sp.max_speed_m_s for sp in dodge.setpoints]
        assert 0.1 - 1e-6 <= min(speeds) < max(speeds) <= 0.5 + 1e-6, speeds
        # Its local grid for the viewer: the disc and its band, robot-centred.
        g = grid.wait(lambda m: map_pb2.CELL_VALUE_LOCAL_OBSTACLE in m.cells, timeout_s=10.0)
        assert (g.width, g.height, g.cell_m) == (300, 300, pytest.approx(0.02))
        assert map_pb2.CELL_VALUE_LOCAL_SAFETY in g.cells
    finally:
        base.close()


def test_obstacle_in_the_robot_zone_stops_at_once(planner, probe):
    _, status = planner
    base = Base(probe, 1.0, 1.0)
    stops = probe.collect("base/stop", base_pb2.StopCommand)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(3, [(1.0, 1.0), (5.0, 1.0)]))
        batches.wait(timeout_s=5.0)
        probe.publish("sensors/obstacles", obstacles((0.8, 1.1, 0.1)), qos=STREAM)
        stop = stops.wait(timeout_s=2.0)
        assert "robot zone" in stop.reason
        stopped = status.wait(lambda s: s.state == S.LOCAL_STATE_STOPPED, timeout_s=2.0)
        assert stopped.error.code == 301
        assert stopped.where.x_m == pytest.approx(1.0, abs=0.05)
        # Cleared: it resumes along the path.
        n = len(batches)
        probe.publish("sensors/obstacles", obstacles(), qos=STREAM)
        resumed = batches.wait(timeout_s=10.0, after=n)
        assert resumed.replace and points(resumed)[0][0] > 1.0
        status.wait(
            lambda s: s.state == S.LOCAL_STATE_FOLLOWING and "resuming" in s.detail, timeout_s=2.0
        )
    finally:
        base.close()


class FakeMapAndPlanner:
    """`map/safety` (really reducing the local safety) and `global_planner/plan`."""

    def __init__(self, probe, *, plan_ok: bool) -> None:
        self.local_safety = SAFETY
        self.safety_requests: list[map_pb2.SafetyRequest] = []
        self.plans: list[S.PlanRequest] = []
        self.plan_ok = plan_ok
        probe.queryable("map/safety", map_pb2.SafetyRequest, map_pb2.SafetyState, self.safety)
        probe.queryable("global_planner/plan", S.PlanRequest, S.PlanResult, self.plan)

    def safety(self, req: map_pb2.SafetyRequest) -> map_pb2.SafetyState:
        self.safety_requests.append(req)
        if req.change == map_pb2.SAFETY_CHANGE_REDUCE:
            self.local_safety *= 1 - req.percent / 100
        elif req.change == map_pb2.SAFETY_CHANGE_RESTORE:
            self.local_safety = SAFETY
        return map_pb2.SafetyState(
            local_safety_m=self.local_safety,
            default_local_safety_m=SAFETY,
            min_safety_m=0.05,
            robot_radius_m=ROBOT_RADIUS,
        )

    def plan(self, req: S.PlanRequest) -> S.PlanResult:
        self.plans.append(req)
        res = S.PlanResult(request_id=req.request_id)
        if not self.plan_ok:
            res.status = S.PLAN_STATUS_NO_PATH
            res.error.code, res.error.reason = 201, "no path even at minimum safety"
            return res
        res.status = S.PLAN_STATUS_OK
        for x, y in [(req.start.x_m, req.start.y_m), (req.start.x_m, 4.5), (6.0, 4.5), (6.0, 1.0)]:
            res.path.waypoints.add(x_m=x, y_m=y)
        return res


def ring(cx: float, cy: float, radius: float, n: int = 24):
    return [
        (
            cx + radius * math.cos(2 * math.pi * k / n),
            cy + radius * math.sin(2 * math.pi * k / n),
            0.2,
        )
        for k in range(n)
    ]


def test_no_way_round_retries_locally_then_asks_for_a_replan_then_blocks(planner, probe):
    _, status = planner
    fake = FakeMapAndPlanner(probe, plan_ok=False)
    base = Base(probe, 1.0, 1.0)
    stops = probe.collect("base/stop", base_pb2.StopCommand)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(4, [(1.0, 1.0), (6.0, 1.0)]))
        status.wait(lambda s: s.state == S.LOCAL_STATE_FOLLOWING, timeout_s=5.0)
        walls = obstacles(*ring(1.0, 1.0, 1.5))
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline and not any(
            s.state == S.LOCAL_STATE_BLOCKED for s in status.messages
        ):
            probe.publish("sensors/obstacles", walls, qos=STREAM)
            time.sleep(0.1)
        blocked = status.wait(lambda s: s.state == S.LOCAL_STATE_BLOCKED, timeout_s=1.0)
        retries = [s.detail for s in status.messages if "retry" in s.detail]
        assert [f"retry {k}/3" in d for k, d in enumerate(retries, 1)] == [True] * 3, retries
        assert len(fake.safety_requests) >= 3
        assert all(r.scope == map_pb2.SAFETY_SCOPE_LOCAL for r in fake.safety_requests)
        assert len(fake.plans) == 1, "one global replan, after the local retries"
        request = fake.plans[0]
        assert len(request.extra_obstacles) == 24 and request.requester == "local_planner"
        assert (request.goal.x_m, request.goal.y_m) == (6.0, 1.0)
        order = [s.state for s in status.messages]
        assert order.index(S.LOCAL_STATE_REPLANNING) < order.index(S.LOCAL_STATE_BLOCKED)
        assert blocked.error.code == 310 and "no path even at minimum safety" in blocked.detail
        assert blocked.where.x_m == pytest.approx(1.0, abs=0.05)
        assert blocked.safety_reductions == 3
        assert stops.messages, "the base was stopped"
    finally:
        base.close()


def test_a_successful_global_replan_is_followed(planner, probe):
    _, status = planner
    fake = FakeMapAndPlanner(probe, plan_ok=True)
    base = Base(probe, 1.0, 1.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(5, [(1.0, 1.0), (6.0, 1.0)]))
        status.wait(lambda s: s.state == S.LOCAL_STATE_FOLLOWING, timeout_s=5.0)
        walls = obstacles(*ring(1.0, 1.0, 1.5))
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline and not fake.plans:
            probe.publish("sensors/obstacles", walls, qos=STREAM)
            time.sleep(0.1)
        assert fake.plans
        probe.publish("sensors/obstacles", obstacles(), qos=STREAM)
        following = status.wait(lambda s: "global replan" in s.detail, timeout_s=10.0)
        assert following.state == S.LOCAL_STATE_FOLLOWING and following.global_replans == 1
        up = batches.wait(
            lambda b: b.replace and all(abs(x - 1.0) < 1e-6 for x, _ in points(b)), timeout_s=10.0
        )
        assert points(up)[-1][1] > 1.5, "along the new path, north first"
    finally:
        base.close()


def test_a_path_is_planned_from_the_pose_and_obstacles_it_holds(planner, probe):
    """A still robot's simulator sends pose and scans on change only: one pose and
    one scan, then silence for longer than the sensed-obstacle hold, then a path.
    The batch comes at once, from that pose, round that obstacle."""
    _, status = planner
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    probe.publish("localizer/pose", localized(1.0, 1.0), qos=STREAM)
    probe.publish("sensors/obstacles", obstacles((2.3, 1.0, 0.15)), qos=STREAM)
    time.sleep(1.0)  # no pose, no scan, no progress from here on
    probe.publish("local_planner/goal", goal(13, [(1.0, 1.0), (6.0, 1.0)]))
    first = batches.wait(timeout_s=10.0)
    assert first.replace
    sent = points(first)
    assert math.dist(sent[0], (1.0, 1.0)) <= 0.4 + 1e-6, "split from the pose it holds"
    clearance = ROBOT_RADIUS + SAFETY + 0.15
    assert all(math.dist(p, (2.3, 1.0)) >= clearance - 0.03 for p in sent), sent
    assert any(abs(y - 1.0) > 0.3 for _, y in sent), "it goes round the obstacle it holds"
    assert not any(s.state == S.LOCAL_STATE_STOPPED for s in status.messages)


def test_preempt_stops_and_clears(planner, probe):
    _, status = planner
    base = Base(probe, 1.0, 1.0, speed_m_s=0.5)
    stops = probe.collect("base/stop", base_pb2.StopCommand)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(6, [(1.0, 1.0), (8.0, 1.0)]))
        batches.wait(timeout_s=5.0)
        probe.publish(
            "brain/preempt", S.Preempt(reason=S.PREEMPT_REASON_USER_TAKEOVER, detail="console")
        )
        stop = stops.wait(timeout_s=2.0)
        assert "preempted" in stop.reason
        stopped = status.wait(lambda s: s.state == S.LOCAL_STATE_STOPPED, timeout_s=2.0)
        assert stopped.error.code == 302
        n = len(batches)
        time.sleep(0.6)
        assert len(batches) == n, "nothing sent after a preempt"
    finally:
        base.close()


def test_blind_guide_splits_without_looking(planner, probe):
    _, status = planner
    base = Base(probe, 1.0, 1.0, speed_m_s=2.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(7, [(1.0, 1.0), (4.0, 1.0)], use_sensors=False))
        batches.wait(timeout_s=5.0)
        for _ in range(5):
            probe.publish("sensors/obstacles", obstacles((2.5, 1.0, 0.2)), qos=STREAM)
            time.sleep(0.05)
        status.wait(lambda s: s.state == S.LOCAL_STATE_ARRIVED, timeout_s=10.0)
        sent = [p for b in batches.messages for p in points(b)]
        assert all(abs(y - 1.0) < 1e-9 for _, y in sent), "straight through: sensors are off"
        assert not any(s.state == S.LOCAL_STATE_DODGING for s in status.messages)
    finally:
        base.close()


def test_static_obstacles_from_the_map_window_are_avoided(planner, probe):
    """A wall across the path in the map service's grid: the planner asks `map/grid`
    and goes round the gap, with no sensed obstacle at all."""
    _, status = planner
    requests: list[map_pb2.GridRequest] = []

    def grid(req: map_pb2.GridRequest) -> map_pb2.GridReply:
        requests.append(req)
        reply = map_pb2.GridReply()
        reply.info.width_m, reply.info.height_m = 10.0, 10.0
        g = reply.grid
        g.origin_x_m, g.origin_y_m, g.cell_m, g.width, g.height = 0.0, 0.0, 0.1, 100, 100
        cells = bytearray([map_pb2.CELL_VALUE_FREE]) * 10000
        # Wall x in [3.0, 3.2], y in [0, 5.5], open above, marked as the map
        # service marks it: every cell it touches (x 2.9-3.3, y 0-5.6).
        for row in range(0, 56):
            for col in (29, 30, 31, 32):
                cells[row * 100 + col] = map_pb2.CELL_VALUE_OBSTACLE
        g.cells = bytes(cells)
        return reply

    probe.queryable("map/grid", map_pb2.GridRequest, map_pb2.GridReply, grid)
    base = Base(probe, 1.5, 5.0, speed_m_s=2.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        probe.publish("local_planner/goal", goal(8, [(1.5, 5.0), (5.0, 5.0)]))
        status.wait(lambda s: s.state == S.LOCAL_STATE_ARRIVED, timeout_s=15.0)
        assert requests and requests[0].half_size_m >= 3.0
        sent = [p for b in batches.messages for p in points(b)]

        def wall_distance(x: float, y: float) -> float:
            dx = max(3.0 - x, 0.0, x - 3.2)
            dy = max(y - 5.5, 0.0)
            return math.hypot(dx, dy)

        # Every setpoint clear of the wall by the robot radius + safety (less a cell or two).
        assert min(wall_distance(x, y) for x, y in sent) >= ROBOT_RADIUS + SAFETY - 0.05, sent
        assert max(y for _, y in sent) < 5.0 + 1.5, "within the allowed deviation"
    finally:
        base.close()


def test_bad_goal_is_rejected_with_a_reason_and_the_service_lives_on(planner, probe):
    svc, status = planner
    probe.publish("local_planner/goal", S.NavGoal(goal_id=9))
    rejected = status.wait(lambda s: s.goal_id == 9, timeout_s=10.0)
    assert rejected.state == S.LOCAL_STATE_STOPPED and rejected.error.code == 320
    assert "neither" in rejected.detail
    probe.publish_raw("local_planner/goal", b"\xff\xff\xff")
    base = Base(probe, 1.0, 1.0, speed_m_s=2.0)
    try:
        probe.publish("local_planner/goal", goal(10, [(1.0, 1.0), (2.0, 1.0)]))
        status.wait(lambda s: s.goal_id == 10 and s.state == S.LOCAL_STATE_ARRIVED, timeout_s=10.0)
        assert svc.running
    finally:
        base.close()


def test_free_navigation_with_only_a_goal_goes_round_what_it_sees(planner, probe):
    """No global path and no map service: the local planner alone gets there."""
    _, status = planner
    base = Base(probe, 1.0, 1.0, speed_m_s=2.0)
    batches = probe.collect("base/setpoints", base_pb2.SetpointBatch)
    try:
        time.sleep(0.2)
        msg = S.NavGoal(goal_id=11, use_sensors=True)
        msg.goal.x_m, msg.goal.y_m = 4.0, 1.0
        probe.publish("sensors/obstacles", obstacles((2.5, 1.0, 0.2)))
        probe.publish("local_planner/goal", msg)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and not any(
            s.state == S.LOCAL_STATE_ARRIVED for s in status.messages
        ):
            probe.publish("sensors/obstacles", obstacles((2.5, 1.0, 0.2)), qos=STREAM)
            time.sleep(0.1)
        arrived = status.wait(lambda s: s.state == S.LOCAL_STATE_ARRIVED, timeout_s=1.0)
        assert arrived.goal_id == 11 and arrived.deviation_m == 0.0
        sent = [p for b in batches.messages for p in points(b)]
        clearance = ROBOT_RADIUS + SAFETY + 0.2
        # The obstacle was seen before the goal (both events, in order): no
        # setpoint ever came near it.
        assert min(math.dist(p, (2.5, 1.0)) for p in sent) >= clearance - 0.05, sent
        assert any(s.state == S.LOCAL_STATE_DODGING for s in status.messages)
    finally:
        base.close()


def test_with_the_real_map_and_global_planner_a_closed_ring_ends_blocked(service, probe):
    """The real guia-map (museo map) and guia-global-planner: the local planner
    follows a real plan, reads the map window, and when sensed obstacles close
    every way its replan request reaches the real planner, which refuses it."""
    status = probe.collect("local_planner/status", S.LocalStatus)
    kept = probe.collect("map/local_obstacles", map_pb2.LocalObstacles)
    service("guia-map", "--map=maps/museo/map.xml")
    service("guia-global-planner")
    service("guia-local-planner", "--cycle-s=0.05")
    start, end = (8.0, 7.0), (10.5, 7.5)
    request = S.PlanRequest(request_id=1, requester="test")
    request.start.x_m, request.start.y_m = start
    request.goal.x_m, request.goal.y_m = end
    plan = probe.query_until("global_planner/plan", request, S.PlanResult)
    assert plan.status == S.PLAN_STATUS_OK, plan
    base = Base(probe, *start)
    try:
        time.sleep(0.2)
        nav = S.NavGoal(goal_id=12, use_sensors=True)
        nav.path.CopyFrom(plan.path)
        nav.goal.x_m, nav.goal.y_m = end
        probe.publish("local_planner/goal", nav)
        status.wait(lambda s: s.state == S.LOCAL_STATE_FOLLOWING, timeout_s=5.0)
        walls = obstacles(*ring(*start, 1.2))
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and not any(
            s.state == S.LOCAL_STATE_BLOCKED for s in status.messages
        ):
            probe.publish("sensors/obstacles", walls, qos=STREAM)
            time.sleep(0.1)
        blocked = status.wait(lambda s: s.state == S.LOCAL_STATE_BLOCKED, timeout_s=1.0)
        assert blocked.error.code == 310
        assert blocked.global_replans == 0 and blocked.safety_reductions == 3
        assert "global replan failed" in blocked.detail, blocked.detail
        assert kept.wait(lambda m: len(m.obstacles) == 24, timeout_s=2.0)
        # The map service took the reductions of the local safety distance.
        state = probe.query("map/safety", map_pb2.SafetyRequest(), map_pb2.SafetyState)
        assert state.local_safety_m < SAFETY
    finally:
        base.close()
