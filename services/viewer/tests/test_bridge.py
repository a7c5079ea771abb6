"""The bridge writes a recording with the entities and counts the messages imply."""

import math
import threading
import time

import pytest
import rerun as rr
from guia.base.v1 import base_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia_viewer.bridge import STREAMS, Bridge, rates_by_key
from guia_viewer.map_fetch import fetch_map
from guia_viewer.recording import entity_rows


class FakeWall:
    """A wall clock the test advances (the throttle's time base)."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def advance(self, dt):
        self.t += dt


def localized(x, *, stamp_s, odom=(0.0, 0.0, 0.0)):
    return localizer_pb2.LocalizedPose(
        pose=common_pb2.Pose2D(x_m=x, stamp_s=stamp_s, frame="map"),
        odom=common_pb2.Pose2D(x_m=odom[0], y_m=odom[1], yaw_rad=odom[2], frame="odom"),
        stamp_s=stamp_s,
    )


def make_bridge(tmp_path, name, **kwargs):
    rec = rr.RecordingStream("guia-test", recording_id=name)
    path = tmp_path / f"{name}.rrd"
    rec.set_sinks(rr.FileSink(str(path)))
    wall = FakeWall()
    bridge = Bridge(rec, robot_radius_m=0.2, sensor_radius_m=2.0, now_mesh_s=lambda: 0.0,
                    now_wall_s=wall, **kwargs)  # fmt: skip
    return bridge, rec, path, wall


def close(rec):
    rec.flush()
    rec.disconnect()


def test_recording_has_every_entity_and_the_unthrottled_counts(tmp_path, planta3, drive_robot):
    bridge, rec, path, wall = make_bridge(tmp_path, "all", rates_hz={})
    bridge.log_map(fetch_map(planta3.query).entries)
    n = drive_robot(bridge, advance=wall.advance)
    close(rec)
    rows = entity_rows(path)
    for entity in [
        "world/map", "world/map/bounds", "world/map/obstacles", "world/map/inflated",
        "world/map/free_bounds", "world/map/grid", "world/map/robot/body",
        "world/map/robot/heading", "world/map/robot/sensor_radius", "world/map/true_pose",
        "world/map/sensors/range", "world/map/paths/global", "world/map/paths/local",
        "world/map/paths/followed", "world/map/setpoints", "world/map/incidents", "world/map/robot/covariance",
        "world/map/robot/yaw_spread", "world/map/pose_error", "world/map/particles",
        "world/map/beacons", "status/localizer", "now/localizer", "plots/localizer/match",
        "status/brain", "status/incidents", "status/sound", "plots/battery/fraction",
    ]:  # fmt: skip
        assert rows[entity] > 0, entity
    assert rows["world/map/robot/body"] == n
    assert rows["world/map/paths/local"] == n
    assert rows["world/map/setpoints"] == n // 4
    assert rows["status/sound"] == 2
    assert rows["status/incidents"] == 1
    assert rows["world/map/particles"] == n // 5
    assert rows["status/localizer"] == 1  # the same mode and reason: one line
    assert rows["now/localizer"] == n // 5


def test_throttled_recording_keeps_the_rate_and_the_last_pose(tmp_path, drive_robot):
    bridge, rec, path, wall = make_bridge(tmp_path, "slow", rates_hz={"pose": 2.0})
    n = drive_robot(bridge, seconds=10.0, pose_hz=10.0, advance=wall.advance)
    wall.advance(1.0)
    bridge.tick()  # the last pose, held back by the throttle, goes out now
    close(rec)
    rows = entity_rows(path)
    assert n == 100
    # 10 s at 2 Hz: about 20 poses instead of 100 (ticks happen at pose arrivals).
    assert 19 <= rows["world/map/robot/body"] <= 22
    # Unthrottled streams are untouched.
    assert rows["world/map/paths/local"] == n
    assert bridge.logged["localizer/pose"] == rows["world/map/robot/body"]


def test_flush_held_logs_a_held_back_pose_when_its_period_is_up_and_stops_on_close(tmp_path):
    rec = rr.RecordingStream("guia-test", recording_id="flush")
    rec.set_sinks(rr.FileSink(str(tmp_path / "flush.rrd")))
    bridge = Bridge(rec, robot_radius_m=0.2, sensor_radius_m=2.0, rates_hz={"pose": 5.0})
    flusher = threading.Thread(target=bridge.flush_held, daemon=True)
    flusher.start()
    bridge.handle("localizer/pose", localized(1.0, stamp_s=1.0))
    bridge.handle("localizer/pose", localized(2.0, stamp_s=1.1))  # held: 0.2 s period
    assert bridge.logged["localizer/pose"] == 1
    deadline = time.monotonic() + 5.0
    while bridge.logged["localizer/pose"] < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert bridge.logged["localizer/pose"] == 2  # the robot is drawn where it stopped
    bridge.close()
    flusher.join(timeout=5.0)
    assert not flusher.is_alive()
    close(rec)


def test_show_all_false_subscribes_fewer_streams(tmp_path):
    bridge, rec, _, _ = make_bridge(tmp_path, "brief", show_all=False)
    keys = {s.key for s in bridge.streams()}
    close(rec)
    assert "localizer/pose" in keys and "global_planner/path" in keys
    assert "localizer/state" in keys and "localizer/particles" in keys
    assert "base/pose" not in keys and "base/odom" not in keys
    assert "sensors/range" not in keys and "base/setpoints" not in keys
    assert len(keys) < len(STREAMS)


def test_a_bad_grid_is_reported_in_the_recording_not_raised(tmp_path):
    from guia.map.v1 import map_pb2

    bridge, rec, path, _ = make_bridge(tmp_path, "badgrid")
    bridge.handle("local_planner/grid", map_pb2.Grid(width=2, height=2, cell_m=0.1, cells=b"\x01"))
    close(rec)
    assert bridge.failed == 1
    assert entity_rows(path)["status/viewer"] == 1


def test_map_errors_are_collected_per_query(planta3):
    from guia.common.v1 import common_pb2

    def query(key, request, reply_type):
        if key == "map/grid":
            raise TimeoutError("no reply from map/grid within 2.0 s")
        reply = planta3.query(key, request, reply_type)
        if key == "map/inflated":
            reply.error.CopyFrom(common_pb2.Error(code=101, reason="map not loaded"))
        return reply

    drawing = fetch_map(query)
    assert not drawing.complete
    assert drawing.errors == [
        "map/inflated: error 101: map not loaded",
        "map/grid: no reply from map/grid within 2.0 s",
    ]
    assert {e.path for e in drawing.entries} >= {"world/map/obstacles", "world/map/bounds"}


def test_unknown_rate_name_is_rejected():
    with pytest.raises(ValueError, match="unknown rate stream"):
        rates_by_key({"poses": 1.0})


def test_grid_classes_are_logged_once_per_grid_entity(tmp_path):
    from guia.map.v1 import map_pb2

    bridge, rec, path, wall = make_bridge(tmp_path, "grids", rates_hz={})
    for i in range(5):
        grid = map_pb2.Grid(origin_x_m=0.1 * i, cell_m=0.1, width=2, height=2, cells=bytes(4))
        bridge.handle("local_planner/grid", grid)
    close(rec)
    static = (
        entity_rows(path)["world/map/local_grid"]
        - entity_rows(path, include_static=False)["world/map/local_grid"]
    )
    assert static == 1
    assert entity_rows(path, include_static=False)["world/map/local_grid"] >= 5


def test_a_state_republished_unchanged_is_logged_once(tmp_path):
    from guia.brain.v1 import brain_pb2

    bridge, rec, path, _ = make_bridge(tmp_path, "states")
    for state in ["user", "user", "user", "guide", "user"]:
        bridge.handle("brain/state", brain_pb2.BrainState(state=state, mode=brain_pb2.MODE_USER))
    close(rec)
    rows = entity_rows(path)
    assert rows["status/brain"] == 3  # user, guide, user
    assert rows["now/brain"] == 5  # the current-state document follows every message


def test_odom_things_are_drawn_on_the_map_through_the_latest_localized_pose(tmp_path):
    bridge, rec, path, _ = make_bridge(tmp_path, "odom", rates_hz={})
    # Before any localized pose, odom is drawn as the map.
    assert bridge.map_from_odom.transform is None
    # The map pose (3, 1, 90°) belongs to the odometry pose (1, 0, 0).
    msg = localized(3.0, stamp_s=1.0, odom=(1.0, 0.0, 0.0))
    msg.pose.y_m, msg.pose.yaw_rad = 1.0, math.pi / 2
    bridge.handle("localizer/pose", msg)
    t = bridge.map_from_odom.transform
    assert t.apply(1.0, 0.0) == pytest.approx((3.0, 1.0))
    assert t.apply(2.0, 0.0) == pytest.approx((3.0, 2.0))  # odom +x is the map's +y
    seen = []
    bridge._log = lambda entries, stamp_s: seen.extend(entries)  # type: ignore[method-assign]
    bridge.handle(
        "sensors/obstacles",
        base_pb2.SensedObstacles(
            frame="odom",
            obstacles=[base_pb2.SensedObstacle(center=common_pb2.Point2(x_m=2.0), radius_m=0.1)],
        ),
    )
    centers = seen[-1].archetype.positions.as_arrow_array().to_pylist()
    assert centers[0] == pytest.approx([3.0, 2.0])
    bridge.handle(
        "sensors/obstacles",
        base_pb2.SensedObstacles(
            frame="map",
            obstacles=[base_pb2.SensedObstacle(center=common_pb2.Point2(x_m=2.0), radius_m=0.1)],
        ),
    )
    assert seen[-1].archetype.positions.as_arrow_array().to_pylist()[0] == pytest.approx([2, 0])
    close(rec)


def test_the_error_line_joins_the_estimate_and_the_truth(tmp_path):
    bridge, rec, path, _ = make_bridge(tmp_path, "error", rates_hz={})
    bridge.handle("localizer/pose", localized(1.0, stamp_s=1.0))
    bridge.handle("sim/true_pose", common_pb2.Pose2D(x_m=1.0, y_m=0.3, stamp_s=1.0))
    close(rec)
    rows = entity_rows(path)
    assert rows["world/map/pose_error"] == 1
    assert rows["world/map/true_pose"] == 1 and rows["world/map/robot/body"] == 1
