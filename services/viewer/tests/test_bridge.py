"""The bridge writes a recording with the entities and counts the messages imply."""

import threading
import time

import rerun as rr
from guia.common.v1 import common_pb2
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
        "world/map/paths/followed", "world/map/setpoints", "world/map/incidents",
        "status/brain", "status/incidents", "status/sound", "plots/battery/fraction",
    ]:  # fmt: skip
        assert rows[entity] > 0, entity
    assert rows["world/map/robot/body"] == n
    assert rows["world/map/paths/local"] == n
    assert rows["world/map/setpoints"] == n // 4
    assert rows["status/sound"] == 2
    assert rows["status/incidents"] == 1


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
    assert bridge.logged["base/pose"] == rows["world/map/robot/body"]


def test_flush_held_logs_a_held_back_pose_when_its_period_is_up_and_stops_on_close(tmp_path):
    rec = rr.RecordingStream("guia-test", recording_id="flush")
    rec.set_sinks(rr.FileSink(str(tmp_path / "flush.rrd")))
    bridge = Bridge(rec, robot_radius_m=0.2, sensor_radius_m=2.0, rates_hz={"pose": 5.0})
    flusher = threading.Thread(target=bridge.flush_held, daemon=True)
    flusher.start()
    bridge.handle("base/pose", common_pb2.Pose2D(x_m=1.0, stamp_s=1.0))
    bridge.handle("base/pose", common_pb2.Pose2D(x_m=2.0, stamp_s=1.1))  # held: 0.2 s period
    assert bridge.logged["base/pose"] == 1
    deadline = time.monotonic() + 5.0
    while bridge.logged["base/pose"] < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert bridge.logged["base/pose"] == 2  # the robot is drawn where it stopped
    bridge.close()
    flusher.join(timeout=5.0)
    assert not flusher.is_alive()
    close(rec)


def test_show_all_false_subscribes_fewer_streams(tmp_path):
    bridge, rec, _, _ = make_bridge(tmp_path, "brief", show_all=False)
    keys = {s.key for s in bridge.streams()}
    close(rec)
    assert "base/pose" in keys and "global_planner/path" in keys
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
    import pytest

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
