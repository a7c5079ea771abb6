"""Messages to archetypes: geometry, colours and the errors on bad grids."""

import math

import numpy as np
import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia_mesh.frames import Rigid
from guia_viewer import geometry as geo
from guia_viewer import scene


def by_path(entries):
    return {(e.path, type(e.archetype).__name__): e for e in entries}


def batch_values(archetype, component):
    """The values of one component of an archetype, as a numpy array."""
    batch = getattr(archetype, component)
    return np.asarray(batch.as_arrow_array().to_pylist(), dtype=object)


def test_circle_is_closed_and_on_the_radius():
    pts = geo.circle((1.0, 2.0), 0.5, segments=12)
    assert len(pts) == 13 and pts[0] == pts[-1]
    for x, y in pts:
        assert math.hypot(x - 1.0, y - 2.0) == pytest.approx(0.5)


def test_beam_end_turns_with_the_robot():
    x, y = geo.beam_end((1.0, 1.0), math.pi / 2, 0.0, 2.0)
    assert (x, y) == pytest.approx((1.0, 3.0))
    x, y = geo.beam_end((0.0, 0.0), math.pi / 2, -math.pi / 2, 1.0)
    assert (x, y) == pytest.approx((1.0, 0.0))


def test_pose_draws_body_heading_and_sensor_circle():
    entries = scene.pose(
        common_pb2.Pose2D(x_m=2.0, y_m=1.0, yaw_rad=math.pi), robot_radius_m=0.2,
        sensor_radius_m=2.0,
    )  # fmt: skip
    got = by_path(entries)
    body = got[("world/map/robot/body", "Points2D")].archetype
    assert batch_values(body, "positions")[0] == pytest.approx([2.0, 1.0])
    assert batch_values(body, "radii")[0] == pytest.approx(0.2)
    arrow = got[("world/map/robot/heading", "Arrows2D")].archetype
    assert batch_values(arrow, "vectors")[0] == pytest.approx([-0.3, 0.0], abs=1e-6)
    ring = got[("world/map/robot/sensor_radius", "LineStrips2D")].archetype
    strip = batch_values(ring, "strips")[0]
    assert max(math.hypot(x - 2.0, y - 1.0) for x, y in strip) == pytest.approx(2.0, rel=1e-6)


def test_paths_have_their_colours():
    path = nav_pb2.Path(
        waypoints=[common_pb2.Point2(x_m=0, y_m=0), common_pb2.Point2(x_m=1, y_m=1)], cost_m=1.41
    )
    g = by_path(scene.global_path(path))[("world/map/paths/global", "LineStrips2D")].archetype
    line = nav_pb2.Polyline(points=path.waypoints)
    red = scene.local_path(line)[0].archetype
    blue = scene.followed(line)[0].archetype

    def rgb(a):
        packed = batch_values(a, "colors")[0]
        return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)

    assert rgb(g) == scene.GLOBAL_PATH
    assert rgb(red) == scene.LOCAL_PATH
    assert rgb(blue) == scene.FOLLOWED
    assert scene.local_path(line)[0].path == "world/map/paths/local"
    assert scene.followed(line)[0].path == "world/map/paths/followed"


def test_short_polyline_clears_the_line():
    one = nav_pb2.Polyline(points=[common_pb2.Point2(x_m=1, y_m=1)])
    assert len(batch_values(scene.local_path(one)[0].archetype, "strips")) == 0


def test_range_scan_hit_and_miss():
    scan = base_pb2.RangeScan(
        pose=common_pb2.Pose2D(x_m=1.0, y_m=1.0, yaw_rad=0.0),
        readings=[
            base_pb2.RangeReading(range_m=0.5, max_range_m=2.0, bearing_rad=0.0, hit=True),
            base_pb2.RangeReading(range_m=0.0, max_range_m=2.0, bearing_rad=math.pi, hit=False),
        ],
    )
    strips = batch_values(scene.range_scan(scan)[0].archetype, "strips")
    assert strips[0][1] == pytest.approx([1.5, 1.0])
    assert strips[1][1] == pytest.approx([-1.0, 1.0], abs=1e-9)


def test_obstacles_labels_exhibits_and_draws_border_and_wall():
    reply = map_pb2.ObstaclesReply(
        info=map_pb2.MapInfo(id="m", width_m=8.0, height_m=5.0, wall_m=0.2),
        obstacles=[
            map_pb2.Obstacle(
                kind=map_pb2.OBSTACLE_KIND_EXHIBIT,
                polygon=common_pb2.Polygon(
                    id="Vitrina1",
                    points=[common_pb2.Point2(x_m=x, y_m=y) for x, y in [(1, 1), (2, 1), (2, 2)]],
                ),
            )
        ],
    )
    got = by_path(scene.obstacles(reply))
    obs = got[("world/map/obstacles", "LineStrips2D")].archetype
    ring = batch_values(obs, "strips")[0]
    assert len(ring) == 4 and list(ring[0]) == list(ring[-1])
    assert batch_values(obs, "labels")[0] == "Vitrina1"
    bounds = batch_values(got[("world/map/bounds", "LineStrips2D")].archetype, "strips")
    assert max(p[0] for p in bounds[0]) == pytest.approx(8.0)
    assert min(p[0] for p in bounds[1]) == pytest.approx(0.2)


def test_grid_becomes_a_placed_segmentation_image():
    g = map_pb2.Grid(
        origin_x_m=-1.0, origin_y_m=2.0, cell_m=0.1, width=3, height=2,
        cells=bytes([1, 2, 3, 4, 5, 1]),
    )  # fmt: skip
    entries = scene.grid(g, "world/map/grid")
    kinds = [type(e.archetype).__name__ for e in entries]
    assert kinds == ["AnnotationContext", "Transform3D", "SegmentationImage"]
    assert entries[0].static and not entries[2].static


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"width": 3, "height": 2, "cell_m": 0.1, "cells": bytes(5)}, "cells holds 5 bytes"),
        ({"width": 0, "height": 2, "cell_m": 0.1, "cells": b""}, "width and height"),
        ({"width": 1, "height": 1, "cell_m": 0.0, "cells": b"\x01"}, "cell_m must be > 0"),
    ],
)
def test_bad_grid_names_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        scene.grid(map_pb2.Grid(**fields), "world/map/grid")


def test_brain_state_text():
    msg = brain_pb2.BrainState(
        state="guide", mode=brain_pb2.MODE_AUTOMATIC, tour_id="t1", current_goal_id="Vitrina1",
        goal_index=1, goal_count=4, detail="leg 2",
    )  # fmt: skip
    assert (
        scene.describe_brain_state(msg) == "guide (automatic) · tour t1 · goal Vitrina1 2/4 · leg 2"
    )
    assert scene.describe_brain_state(brain_pb2.BrainState()) == "? (?)"


def test_incident_level_and_marker():
    inc = common_pb2.Incident(
        kind="blocked", detail="table", source="brain", severity=common_pb2.SEVERITY_ERROR,
        where=common_pb2.Point2(x_m=1.0, y_m=1.0),
    )  # fmt: skip
    entries = scene.incident(inc)
    log = entries[0].archetype
    assert batch_values(log, "level")[0] == "ERROR"
    assert entries[1].path == "world/map/incidents"
    no_where = scene.incident(common_pb2.Incident(kind="sound_missing"))
    assert len(no_where) == 1


def rgb_of(packed):
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


def test_covariance_ellipse_has_the_2_sigma_axes_along_the_eigenvectors():
    # σx = 0.3 m, σy = 0.1 m, then turned by 30°.
    turn = math.radians(30.0)
    c, s = math.cos(turn), math.sin(turn)
    vx, vy = 0.3**2, 0.1**2
    cxx, cxy, cyy = c * c * vx + s * s * vy, c * s * (vx - vy), s * s * vx + c * c * vy
    ring = geo.covariance_ellipse((1.0, 2.0), cxx, cxy, cyy, sigmas=2.0, segments=360)
    assert ring[0] == ring[-1]
    radii = [math.hypot(x - 1.0, y - 2.0) for x, y in ring]
    assert max(radii) == pytest.approx(0.6, rel=1e-3)
    assert min(radii) == pytest.approx(0.2, rel=1e-3)
    far = ring[radii.index(max(radii))]
    angle = math.atan2(far[1] - 2.0, far[0] - 1.0) % math.pi
    assert angle == pytest.approx(turn, abs=0.02)
    # A broken (negative) covariance collapses instead of raising.
    flat = geo.covariance_ellipse((0.0, 0.0), -1.0, 0.0, 0.04)
    assert max(abs(x) for x, _ in flat) == pytest.approx(0.0, abs=1e-9)


def test_wedge_spans_the_yaw_spread():
    sector = geo.wedge((0.0, 0.0), math.pi / 2, 0.2, 1.0, segments=4)
    assert sector[0] == sector[-1] == (0.0, 0.0)
    ends = [math.atan2(y, x) for x, y in sector[1:-1]]
    assert min(ends) == pytest.approx(math.pi / 2 - 0.2)
    assert max(ends) == pytest.approx(math.pi / 2 + 0.2)


def test_localized_pose_draws_the_robot_its_ellipse_and_wedge_labelled_with_the_mode():
    msg = localizer_pb2.LocalizedPose(
        pose=common_pb2.Pose2D(x_m=2.0, y_m=1.0, yaw_rad=0.0),
        covariance=[0.04, 0, 0, 0, 0.01, 0, 0, 0, 0.01],
        mode=localizer_pb2.LOCALIZER_MODE_RELOCALIZING,
    )
    got = by_path(scene.localized_pose(msg, robot_radius_m=0.2, sensor_radius_m=2.0))
    body = got[("world/map/robot/body", "Points2D")].archetype
    assert batch_values(body, "labels")[0] == "relocalizing"
    ellipse = batch_values(got[("world/map/robot/covariance", "LineStrips2D")].archetype, "strips")
    assert max(abs(x - 2.0) for x, _ in ellipse[0]) == pytest.approx(0.4, rel=1e-3)
    wedge = batch_values(got[("world/map/robot/yaw_spread", "LineStrips2D")].archetype, "strips")
    assert len(wedge) == 1
    # No covariance (odometry mode, say): the ellipse and wedge are cleared.
    msg.ClearField("covariance")
    got = by_path(scene.localized_pose(msg, robot_radius_m=0.2, sensor_radius_m=2.0))
    strips = got[("world/map/robot/covariance", "LineStrips2D")].archetype
    assert len(batch_values(strips, "strips")) == 0
    msg.covariance.extend([1.0, 2.0])
    with pytest.raises(ValueError, match="covariance holds 2 values"):
        scene.localized_pose(msg, robot_radius_m=0.2, sensor_radius_m=2.0)


def test_particles_are_darker_for_more_weight():
    msg = localizer_pb2.Particles(
        x_m=[1.0, 2.0, 3.0], y_m=[0.0, 0.0, 0.0], yaw_rad=[0, 0, 0], weight=[0.0, 0.5, 1.0]
    )
    points = scene.particles(msg)[0].archetype
    colors = [rgb_of(c) for c in batch_values(points, "colors")]
    assert colors[0] == scene.PARTICLE_LIGHT and colors[2] == scene.PARTICLE_DARK
    assert sum(colors[0]) > sum(colors[1]) > sum(colors[2])
    assert batch_values(points, "positions")[1] == pytest.approx([2.0, 0.0])
    assert (
        len(batch_values(scene.particles(localizer_pb2.Particles())[0].archetype, "positions")) == 0
    )
    with pytest.raises(ValueError, match="x_m has 3 values"):
        scene.particles(localizer_pb2.Particles(x_m=[1, 2, 3], y_m=[1], yaw_rad=[1, 2, 3]))


def test_localizer_state_log_document_and_plot():
    msg = localizer_pb2.LocalizerState(
        mode=localizer_pb2.LOCALIZER_MODE_LOST, reason="readings do not match the map for 2.0 s",
        particles=500, match=0.31, used_beams=10, skipped_beams=4, beacons=2,
    )  # fmt: skip
    got = by_path(scene.localizer_state(msg))
    log = got[("status/localizer", "TextLog")].archetype
    assert batch_values(log, "text")[0] == "lost: readings do not match the map for 2.0 s"
    assert batch_values(log, "level")[0] == "WARN"
    doc = batch_values(got[("now/localizer", "TextDocument")].archetype, "text")[0]
    assert "match 0.31" in doc and "500 particles" in doc and "4 skipped" in doc
    assert scene.mode_name(99) == "mode 99"


def test_odom_scans_and_obstacles_are_put_on_the_map():
    # The map from odom: a quarter turn, then 1 m along x.
    to_map = Rigid(1.0, 0.0, math.pi / 2)
    scan = base_pb2.RangeScan(
        pose=common_pb2.Pose2D(x_m=1.0, y_m=0.0, yaw_rad=0.0, frame="odom"),
        readings=[base_pb2.RangeReading(range_m=0.5, max_range_m=2.0, bearing_rad=0.0, hit=True)],
    )
    strip = batch_values(scene.range_scan(scan, to_map)[0].archetype, "strips")[0]
    assert strip[0] == pytest.approx([1.0, 1.0])
    assert strip[1] == pytest.approx([1.0, 1.5])
    sensed = base_pb2.SensedObstacles(
        obstacles=[base_pb2.SensedObstacle(center=common_pb2.Point2(x_m=2.0), radius_m=0.1)]
    )
    center = batch_values(scene.sensed_obstacles(sensed, to_map)[0].archetype, "positions")[0]
    assert center == pytest.approx([1.0, 2.0])


def test_glass_cases_and_beacons_are_drawn():
    reply = map_pb2.ObstaclesReply(
        info=map_pb2.MapInfo(id="m", width_m=8.0, height_m=5.0),
        obstacles=[
            map_pb2.Obstacle(
                kind=map_pb2.OBSTACLE_KIND_EXHIBIT, glass=True,
                polygon=common_pb2.Polygon(
                    id="V1", points=[common_pb2.Point2(x_m=x, y_m=y) for x, y in [(1, 1), (2, 1), (2, 2)]]
                ),
            ),
            map_pb2.Obstacle(
                kind=map_pb2.OBSTACLE_KIND_EXHIBIT,
                polygon=common_pb2.Polygon(
                    id="V2", points=[common_pb2.Point2(x_m=x, y_m=y) for x, y in [(3, 1), (4, 1), (4, 2)]]
                ),
            ),
        ],
        beacons=[map_pb2.Beacon(id="b1", position=common_pb2.Point2(x_m=0.1, y_m=4.9))],
    )  # fmt: skip
    got = by_path(scene.obstacles(reply))
    colors = batch_values(got[("world/map/obstacles", "LineStrips2D")].archetype, "colors")
    assert [rgb_of(c) for c in colors] == [scene.GLASS, scene.EXHIBIT]
    beacons = got[("world/map/beacons", "Points2D")].archetype
    assert batch_values(beacons, "positions")[0] == pytest.approx([0.1, 4.9])
    assert batch_values(beacons, "labels")[0] == "b1"


def test_safety_zones_go_round_the_robot_and_the_holding_one_is_red():
    from guia.base.v1 import safety_pb2

    msg = safety_pb2.SafetyMonitorState(enabled=True, holding=True, zone="stop", cap_m_s=0.0)
    for name in ("stop", "slow"):
        zone = msg.zones.add(name=name)
        for x, y in ((0.0, -0.2), (0.3, -0.2), (0.3, 0.2), (0.0, 0.2)):
            zone.polygon.add(x_m=x, y_m=y)
    [entry] = scene.safety_zones(msg, 1.0, 2.0, math.pi / 2)
    strips = batch_values(entry.archetype, "strips")
    assert len(strips) == 2 and len(strips[0]) == 5  # closed
    assert strips[0][1] == pytest.approx([1.2, 2.3])  # (0.3, -0.2) turned a quarter left
    colors = batch_values(entry.archetype, "colors")
    assert colors[0] != colors[1]
