"""A synthetic seed scene (the seed's planta3 corridor) fed through the bridge."""

import math

import pytest
from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2


def pt(x, y):
    return common_pb2.Point2(x_m=x, y_m=y)


def rect(x0, y0, x1, y1, id_=""):
    return common_pb2.Polygon(id=id_, points=[pt(x0, y0), pt(x1, y0), pt(x1, y1), pt(x0, y1)])


class Planta3:
    """The seed's planta3: a 6 x 2 m corridor with a 4.4 x 1 m table in the middle."""

    info = map_pb2.MapInfo(id="planta3", width_m=6.0, height_m=2.0, wall_m=0.1, version=1)

    def obstacles(self):
        return map_pb2.ObstaclesReply(
            info=self.info,
            obstacles=[
                map_pb2.Obstacle(
                    polygon=rect(0.8, 0.5, 5.2, 1.5, "mesa"), kind=map_pb2.OBSTACLE_KIND_EXHIBIT
                ),
                map_pb2.Obstacle(
                    polygon=rect(5.5, 1.6, 5.8, 1.8, "vitrina"),
                    kind=map_pb2.OBSTACLE_KIND_EXHIBIT,
                    glass=True,
                ),
            ],
            beacons=[
                map_pb2.Beacon(id="b1", position=pt(0.1, 0.1)),
                map_pb2.Beacon(id="b2", position=pt(5.9, 1.9)),
            ],
        )

    def inflated(self):
        return map_pb2.InflatedReply(
            info=self.info, radius_m=0.2, safety_m=0.2,
            polygons=[rect(0.4, 0.1, 5.6, 1.9)], free_bounds=rect(0.5, 0.5, 5.5, 1.5),
        )  # fmt: skip

    def grid(self):
        cell = 0.1
        w, h = 60, 20
        cells = bytearray([map_pb2.CELL_VALUE_FREE]) * (w * h)
        for r in range(h):
            for c in range(w):
                x, y = (c + 0.5) * cell, (r + 0.5) * cell
                if 0.8 <= x <= 5.2 and 0.5 <= y <= 1.5:
                    cells[r * w + c] = map_pb2.CELL_VALUE_OBSTACLE
                elif 0.4 <= x <= 5.6 and 0.1 <= y <= 1.9:
                    cells[r * w + c] = map_pb2.CELL_VALUE_SAFETY
        return map_pb2.GridReply(
            info=self.info,
            grid=map_pb2.Grid(cell_m=cell, width=w, height=h, cells=bytes(cells), frame="map"),
        )

    def query(self, key, request, reply_type):
        reply = {"map/obstacles": self.obstacles, "map/inflated": self.inflated,
                 "map/grid": self.grid}[key]()  # fmt: skip
        assert isinstance(reply, reply_type)
        return reply


#: The base's odometry has drifted: odom = map moved by ODOM_SHIFT (no turn), so the
#: robot's odometry pose is (x - 0.5, y - 0.2) where the localizer puts it at (x, y).
ODOM_SHIFT = (-0.5, -0.2)


def odom_of(x, y):
    return (x + ODOM_SHIFT[0], y + ODOM_SHIFT[1])


def drive(bridge, *, seconds=10.0, pose_hz=10.0, advance=None):
    """Feed `seconds` of a robot going round the table: localized poses (with the drifted
    odometry they belong to), particles, the truth, scans and setpoints in `odom`, paths,
    states."""
    path = nav_pb2.Path(
        waypoints=[pt(0.3, 1.0), pt(0.6, 0.3), pt(5.4, 0.3), pt(5.7, 1.0)], cost_m=5.9,
        safety_m=0.1,
    )  # fmt: skip
    bridge.handle("global_planner/path", path)
    bridge.handle(
        "brain/state",
        brain_pb2.BrainState(state="guide", mode=brain_pb2.MODE_AUTOMATIC, tour_id="t1",
                             current_goal_id="salida", goal_index=0, goal_count=1, stamp_s=0.01),
    )  # fmt: skip
    bridge.handle(
        "sound/started", sound_pb2.SoundStarted(sound_id="bienvenida", duration_s=3.2, stamp_s=0.02)
    )
    n = int(seconds * pose_hz)
    for i in range(n):
        t = i / pose_hz
        if advance is not None:
            advance(1.0 / pose_hz)
        x = 0.6 + 4.8 * i / n
        pose = common_pb2.Pose2D(x_m=x, y_m=0.3, yaw_rad=0.0, stamp_s=t + 0.05, frame="map")
        ox, oy = odom_of(x, 0.3)
        odom = common_pb2.Pose2D(x_m=ox, y_m=oy, yaw_rad=0.0, stamp_s=t + 0.05, frame="odom")
        bridge.handle(
            "localizer/pose",
            localizer_pb2.LocalizedPose(
                pose=pose, odom=odom, mode=localizer_pb2.LOCALIZER_MODE_TRACKING,
                covariance=[0.01, 0.002, 0, 0.002, 0.004, 0, 0, 0, 0.02], stamp_s=t + 0.05,
            ),
        )  # fmt: skip
        bridge.handle("sim/true_pose", common_pb2.Pose2D(x_m=x + 0.03, y_m=0.31, stamp_s=t + 0.05))
        if i % 5 == 0:
            bridge.handle(
                "localizer/particles",
                localizer_pb2.Particles(
                    x_m=[x - 0.05, x, x + 0.05], y_m=[0.3, 0.32, 0.28], yaw_rad=[0.0, 0.1, -0.1],
                    weight=[0.2, 0.5, 0.3], stamp_s=t + 0.05,
                ),
            )  # fmt: skip
            bridge.handle(
                "localizer/state",
                localizer_pb2.LocalizerState(
                    mode=localizer_pb2.LOCALIZER_MODE_TRACKING, reason="converged",
                    particles=300, match=0.8, used_beams=12, skipped_beams=1, stamp_s=t + 0.05,
                ),
            )  # fmt: skip
        bridge.handle(
            "sensors/range",
            base_pb2.RangeScan(
                pose=odom, stamp_s=t + 0.05,
                readings=[
                    base_pb2.RangeReading(sensor_index=k, bearing_rad=b, range_m=0.2 + 0.1 * k,
                                          max_range_m=2.0, hit=abs(b) > 1.0)
                    for k, b in enumerate([-math.pi / 2, -math.pi / 4, 0.0, math.pi / 4,
                                           math.pi / 2])
                ],
            ),
        )  # fmt: skip
        bridge.handle(
            "local_planner/path",
            nav_pb2.Polyline(points=[pt(x, 0.3), pt(min(x + 1.2, 5.4), 0.3)], stamp_s=t + 0.05),
        )
        bridge.handle(
            "local_planner/followed",
            nav_pb2.Polyline(points=[pt(0.6, 0.3), pt(x, 0.3)], stamp_s=t + 0.05),
        )
        if i % 4 == 0:
            bridge.handle(
                "base/setpoints",
                base_pb2.SetpointBatch(
                    batch_id=i, stamp_s=t + 0.05, frame="odom",
                    setpoints=[base_pb2.Setpoint(point=pt(*odom_of(x + 0.4 * k, 0.3)),
                                                 max_speed_m_s=0.3)
                               for k in range(1, 4)],
                ),
            )  # fmt: skip
            bridge.handle(
                "base/battery", base_pb2.Battery(fraction=1.0 - t / 100, voltage_v=12.0, stamp_s=t)
            )
        bridge.tick()
    bridge.handle(
        "incidents",
        common_pb2.Incident(kind="blocked", detail="visitor in the way", source="local_planner",
                            severity=common_pb2.SEVERITY_WARNING, where=pt(5.0, 0.3),
                            stamp_s=seconds),
    )  # fmt: skip
    bridge.handle("sound/finished", sound_pb2.SoundFinished(sound_id="bienvenida", stamp_s=seconds))
    return n


@pytest.fixture
def planta3():
    return Planta3()


@pytest.fixture
def drive_robot():
    return drive
