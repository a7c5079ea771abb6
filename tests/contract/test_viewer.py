"""guia-viewer as a black box: the probe plays the map service and the robot; the
viewer records to an .rrd that the test reads back (rerun's own reader)."""

from __future__ import annotations

import signal
import threading
import time

import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia_mesh import EVENT, STREAM, Node
from guia_testing.messages import localized
from guia_viewer.recording import component_rows, entity_rows


def pt(x, y):
    return common_pb2.Point2(x_m=x, y_m=y)


def rect(x0, y0, x1, y1, id_=""):
    return common_pb2.Polygon(id=id_, points=[pt(x0, y0), pt(x1, y0), pt(x1, y1), pt(x0, y1)])


class FakeMap:
    """map/obstacles, map/inflated and map/grid on the probe, counting the asks."""

    info = map_pb2.MapInfo(id="planta3", width_m=6.0, height_m=2.0, wall_m=0.1, version=1)

    def __init__(self, probe):
        self.asked = {"obstacles": 0, "inflated": 0, "grid": 0}
        probe.queryable("map/obstacles", map_pb2.ObstaclesRequest, map_pb2.ObstaclesReply,
                        self.obstacles)  # fmt: skip
        probe.queryable("map/inflated", map_pb2.InflatedRequest, map_pb2.InflatedReply,
                        self.inflated)  # fmt: skip
        probe.queryable("map/grid", map_pb2.GridRequest, map_pb2.GridReply, self.grid)

    def obstacles(self, req):
        self.asked["obstacles"] += 1
        return map_pb2.ObstaclesReply(
            info=self.info,
            obstacles=[map_pb2.Obstacle(polygon=rect(0.8, 0.5, 5.2, 1.5, "mesa"),
                                        kind=map_pb2.OBSTACLE_KIND_EXHIBIT)],
        )  # fmt: skip

    def inflated(self, req):
        self.asked["inflated"] += 1
        return map_pb2.InflatedReply(info=self.info, radius_m=0.2, safety_m=0.6,
                                     polygons=[rect(0.0, 0.0, 6.0, 2.0)])  # fmt: skip

    def grid(self, req):
        self.asked["grid"] += 1
        g = map_pb2.Grid(cell_m=0.1, width=60, height=20, cells=bytes([1]) * 1200)
        return map_pb2.GridReply(info=self.info, grid=g)


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"{what} within {timeout_s} s"
        time.sleep(0.05)


def test_recording_holds_the_map_the_robot_the_paths_and_the_events(service, probe, tmp_path):
    fake_map = FakeMap(probe)
    rrd = tmp_path / "run.rrd"
    viewer = service("guia-viewer", f"--record={rrd}", "--pose-rate-hz=0")
    wait_for(lambda: fake_map.asked["grid"] >= 1, 10.0, "the viewer asks the map for its grid")
    for i in range(30):
        probe.publish("localizer/pose", localized(0.5 + 0.1 * i, 0.3, stamp_s=i * 0.1),
                      qos=STREAM)  # fmt: skip
        time.sleep(0.02)  # keep-last stream: a pause so each one is delivered
    probe.publish("sim/true_pose", common_pb2.Pose2D(x_m=3.4, y_m=0.35, stamp_s=3.0), qos=STREAM)
    probe.publish(
        "localizer/particles",
        localizer_pb2.Particles(x_m=[3.3, 3.4], y_m=[0.3, 0.3], yaw_rad=[0, 0], weight=[1, 2]),
        qos=STREAM,
    )
    for reason in ("converged", "converged", "readings do not match the map for 2.0 s"):
        probe.publish(
            "localizer/state",
            localizer_pb2.LocalizerState(mode=localizer_pb2.LOCALIZER_MODE_TRACKING, reason=reason,
                                         particles=300, match=0.8),
        )  # fmt: skip
    probe.publish("global_planner/path", nav_pb2.Path(waypoints=[pt(0.3, 0.3), pt(5.7, 0.3)]))
    probe.publish(
        "base/setpoints",
        base_pb2.SetpointBatch(
            batch_id=1, setpoints=[base_pb2.Setpoint(point=pt(1.0, 0.3), max_speed_m_s=0.3)]
        ),
    )
    for state in ("idle", "guide", "blocked"):
        probe.publish(
            "brain/state", brain_pb2.BrainState(state=state, mode=brain_pb2.MODE_AUTOMATIC)
        )
    incident = common_pb2.Incident(kind="blocked", detail="visitor",
                                   severity=common_pb2.SEVERITY_WARNING)  # fmt: skip
    probe.publish("incidents", incident)
    # map/changed makes it fetch the map again.
    probe.publish("map/changed", map_pb2.MapChanged(info=FakeMap.info, reason="safety reduced"))
    wait_for(lambda: fake_map.asked["grid"] >= 2, 10.0, "a refetch after map/changed")
    time.sleep(0.5)
    assert viewer.stop() == 0, viewer.log_text()
    rows = entity_rows(rrd)
    assert rows["world/map/obstacles"] == 2  # at start and after map/changed
    assert rows["world/map/inflated"] == 2
    assert rows["world/map/grid"] >= 2
    assert 20 <= rows["world/map/robot/body"] <= 30  # keep-last: a few may be merged
    assert rows["world/map/paths/global"] == 1
    assert rows["world/map/setpoints"] == 1
    assert rows["status/brain"] == 3
    assert rows["status/incidents"] == 1
    assert rows["status/map"] == 1
    assert rows["world/map/robot/covariance"] >= 20
    assert rows["world/map/pose_error"] >= 1
    assert rows["world/map/particles"] == 1
    assert rows["status/localizer"] == 2  # a line per change
    assert rows["now/localizer"] == 3
    assert "status/viewer" not in rows  # nothing it could not draw


def test_odom_sensors_are_drawn_where_the_localizer_puts_the_robot(service, probe, tmp_path):
    """The base's obstacles come in its `odom` frame; the recording has them on the map."""
    fake_map = FakeMap(probe)
    rrd = tmp_path / "odom.rrd"
    viewer = service("guia-viewer", f"--record={rrd}", "--obstacles-rate-hz=0")
    wait_for(lambda: fake_map.asked["grid"] >= 1, 10.0, "the viewer asks the map for its grid")
    # The odometry thinks it is at (1, 0) heading +x; the localizer says (3, 1) heading +y.
    for _ in range(3):
        probe.publish("localizer/pose", localized(3.0, 1.0, yaw_rad=1.5707963267948966,
                                                  odom=(1.0, 0.0, 0.0), stamp_s=1.0),
                      qos=STREAM)  # fmt: skip
        time.sleep(0.1)
    sensed = base_pb2.SensedObstacles(
        frame="odom", stamp_s=1.1,
        obstacles=[base_pb2.SensedObstacle(center=pt(2.0, 0.0), radius_m=0.1)],
    )  # fmt: skip
    probe.publish("sensors/obstacles", sensed, qos=STREAM)
    wait_for(lambda: entity_rows(rrd)["world/map/sensors/obstacles"] >= 1, 10.0,
             "the sensed obstacle in the recording")  # fmt: skip
    assert viewer.stop() == 0, viewer.log_text()
    centers = component_rows(rrd, "world/map/sensors/obstacles")
    # 1 m ahead of the odometry pose is 1 m ahead on the map: (3, 2), not (2, 0).
    assert centers[-1][0] == pytest.approx([3.0, 2.0], abs=1e-6)


def test_a_burst_of_map_changes_is_one_refetch_and_the_last_is_never_lost(service, probe,
                                                                            tmp_path):  # fmt: skip
    fake_map = FakeMap(probe)
    service("guia-viewer", f"--record={tmp_path / 'burst.rrd'}", "--map-rate-hz=0.5")
    wait_for(lambda: fake_map.asked["grid"] >= 1, 10.0, "the first fetch")
    for version in range(2, 22):  # 20 changes in 1 s: local obstacles refreshed at 20 Hz
        info = map_pb2.MapInfo(id="planta3", version=version)
        probe.publish("map/changed", map_pb2.MapChanged(info=info, reason="local_obstacles"))
        time.sleep(0.05)
    wait_for(lambda: fake_map.asked["grid"] >= 2, 5.0, "the coalesced refetch")
    time.sleep(2.5)  # a period and more: nothing else was asked for
    assert fake_map.asked == {"obstacles": 2, "inflated": 2, "grid": 2}


def test_viewer_waits_for_a_map_that_comes_late(service, probe, tmp_path):
    rrd = tmp_path / "late.rrd"
    viewer = service("guia-viewer", f"--record={rrd}", "--refresh-s=0.2")
    time.sleep(1.0)  # no map service yet: it keeps asking
    fake_map = FakeMap(probe)
    wait_for(lambda: fake_map.asked["grid"] >= 1, 10.0, "the viewer retries the map")
    time.sleep(0.3)
    viewer.stop()
    assert entity_rows(rrd)["world/map/obstacles"] >= 1


def _robot_pipeline(mesh, n):
    """A producer (the brain) and a consumer (the console) exchanging `n` events."""
    consumer = Node("consumer", mesh.options())
    got: list[int] = []
    done = threading.Event()

    def on_state(msg):
        got.append(int(msg.detail))
        if len(got) == n:
            done.set()

    consumer.subscribe("brain/state", brain_pb2.BrainState, on_state, qos=EVENT)
    producer = Node("producer", mesh.options())
    pub = producer.publisher("brain/state", brain_pb2.BrainState, EVENT)
    big = bytes(200_000)  # a big grid each time, to fill the viewer's queue when it hangs
    grid_pub = producer.publisher("local_planner/grid", map_pb2.Grid, STREAM)
    time.sleep(0.5)
    start = time.monotonic()
    for i in range(n):
        pub.put(brain_pb2.BrainState(state="guide", detail=str(i)))
        grid_pub.put(map_pb2.Grid(cell_m=0.1, width=400, height=500, cells=big))
    put_s = time.monotonic() - start
    done.wait(10.0)
    elapsed = time.monotonic() - start
    producer.close()
    consumer.close()
    return got, put_s, elapsed


def test_a_dead_or_hung_viewer_never_holds_the_robot_back(service, probe, mesh, tmp_path):
    n = 300
    baseline, base_put_s, _ = _robot_pipeline(mesh, n)
    assert baseline == list(range(n))

    viewer = service("guia-viewer", f"--record={tmp_path / 'v.rrd'}")
    viewer.signal(signal.SIGSTOP)  # hung: its socket stays open, nobody reads it
    try:
        hung, hung_put_s, hung_s = _robot_pipeline(mesh, n)
    finally:
        viewer.signal(signal.SIGCONT)
    assert hung == list(range(n)), f"{len(hung)} of {n} events with the viewer hung"
    assert hung_s < 10.0

    viewer.signal(signal.SIGKILL)
    viewer.proc.wait(5)
    dead, _, dead_s = _robot_pipeline(mesh, n)
    assert dead == list(range(n))
    assert dead_s < 10.0
    print(f"puts of {n} events + grids: alone {base_put_s:.2f} s, viewer hung {hung_put_s:.2f} s; "
          f"all delivered: hung {hung_s:.2f} s, dead {dead_s:.2f} s")  # fmt: skip


def test_a_viewer_that_connects_late_to_the_served_port_draws_the_robot(service, probe,
                                                                        tmp_path):  # fmt: skip
    """Live mode: the bridge serves; a (headless) Rerun viewer connects afterwards, gets the
    history kept by the server, and draws the robot (blue) with its heading (red)."""
    import subprocess

    import numpy as np
    from guia_testing.mesh import free_port
    from guia_testing.paths import VENV_BIN
    from guia_testing.system import skip_unless_missing
    from PIL import Image

    serve_port = free_port()
    service("guia-viewer", f"--serve-port={serve_port}")
    probe.publish("brain/state", brain_pb2.BrainState(state="guide", mode=brain_pb2.MODE_USER))
    for i in range(10):
        probe.publish("localizer/pose", localized(1.0 + 0.05 * i, 1.0, 0.5), qos=STREAM)
        time.sleep(0.05)
    png = tmp_path / "live.png"
    proc = subprocess.run(
        [str(VENV_BIN / "rerun"), "--headless", "--bind", "127.0.0.1", "--port", str(free_port()),
         "--window-size", "1280x720", f"rerun+http://127.0.0.1:{serve_port}/proxy",
         "--screenshot-to", str(png)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    if proc.returncode != 0 and ("wgpu" in proc.stderr.lower() or "adapter" in proc.stderr.lower()):
        skip_unless_missing(
            "mesa-vulkan-drivers", f"no GPU adapter for the headless viewer: {proc.stderr[-300:]}"
        )
    assert proc.returncode == 0, proc.stderr[-2000:]
    pixels = np.asarray(Image.open(png).convert("RGB")).astype(int)

    def count(rgb, tol=40):
        return int((np.abs(pixels - np.array(rgb)).max(axis=2) < tol).sum())

    assert count((30, 90, 230)) > 2000, "no robot-blue disc in the live view"
    assert count((230, 30, 30)) > 100, "no red heading arrow in the live view"


def test_the_sim_manifest_gives_flags_the_viewer_accepts():
    from guia_launcher.manifest import load
    from guia_testing.paths import REPO
    from guia_viewer.main import build_parser

    manifest = load(REPO / "deploy" / "sim.toml", resolve=False)
    spec = manifest.services["viewer"]
    args = build_parser().parse_args(spec.argv(manifest.mesh_flags(spec.host))[1:])
    assert args.clock == "sim" and args.show_all is True
    assert args.pose_rate_hz == 10.0 and args.local_grid_rate_hz == 1.0
    assert args.serve_port is None and args.record is None  # serves on 9877 by default


def test_with_the_real_map_service_the_recording_holds_planta3(service, probe, tmp_path):
    """guia-map serves the seed's planta3; the viewer draws its obstacle, inflation, grid."""
    from guia_testing.paths import REPO

    rrd = tmp_path / "planta3.rrd"
    service("guia-map", f"--map={REPO / 'maps' / 'planta3' / 'map.xml'}", "--safety-m=0.2")
    viewer = service("guia-viewer", f"--record={rrd}")
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        probe.publish("localizer/pose", localized(0.4, 1.0), qos=STREAM)
        time.sleep(0.2)
        rows = entity_rows(rrd)
        if rows["world/map/grid"] and rows["world/map/inflated"]:
            break
    assert viewer.stop() == 0, viewer.log_text()
    rows = entity_rows(rrd)
    assert rows["world/map/obstacles"] >= 1, rows
    assert rows["world/map/inflated"] >= 1 and rows["world/map/grid"] >= 1, rows
    assert rows["world/map/robot/body"] >= 1
    assert "status/viewer" not in rows  # nothing it could not draw


def test_with_the_real_map_service_the_museum_beacons_and_glass_are_drawn(service, probe,
                                                                          tmp_path):  # fmt: skip
    from guia_testing.paths import REPO

    rrd = tmp_path / "museo.rrd"
    service("guia-map", f"--map={REPO / 'maps' / 'museo' / 'map_beacons.xml'}")
    viewer = service("guia-viewer", f"--record={rrd}")
    wait_for(lambda: entity_rows(rrd)["world/map/beacons"] >= 1, 15.0, "the beacons drawn")
    assert viewer.stop() == 0, viewer.log_text()
    beacons = component_rows(rrd, "world/map/beacons")[-1]
    assert len(beacons) == 6 and beacons[0] == pytest.approx([0.3, 0.3])  # float32 in Rerun
    labels = component_rows(rrd, "world/map/obstacles", "LineStrips2D:labels")[-1]
    colors = component_rows(rrd, "world/map/obstacles", "LineStrips2D:colors")[-1]
    glass = sorted(label for label, c in zip(labels, colors, strict=True) if c == 0x50C8E6FF)
    assert glass == ["altair_8800", "ibm_pc", "maquina_diferencial"]
