"""Messages to Rerun archetypes: pure functions, one per message kind.

Each function takes a decoded protobuf message and returns the `Entry`s to log
(entity path, archetype, static or on the timeline). Nothing here touches the
mesh or a recording stream, so every drawing rule is unit-tested on its own.

Entity layout: `world` is the 2D view's root; `world/map` is the map frame
(metres, y up: a y-flip under `world`, whose screen y points down). Event
logs go under `status/`, the current brain state, battery and sound under
`now/`, numbers under `plots/`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
from guia.base.v1 import base_pb2, safety_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh.frames import Rigid

from guia_viewer import geometry as geo

MAP = "world/map"

# Colours of the seed's 2D environment (chapter 6, Fig 41) and the paths.
BLACK = (20, 20, 20)
EXHIBIT = (60, 60, 140)
LOCAL_OBSTACLE = (230, 120, 20)
INFLATED = (230, 200, 0)
WALL = (90, 90, 90)
ROBOT = (30, 90, 230)
HEADING = (230, 30, 30)
TRUE_POSE = (40, 180, 80)
GLOBAL_PATH = (0, 170, 0)
LOCAL_PATH = (220, 0, 0)
FOLLOWED = (0, 90, 255)
SETPOINT = (170, 0, 170)
SENSED = (255, 140, 0)
BEAM_HIT = (255, 90, 60)
ZONE_IDLE = (150, 150, 150)
ZONE_ACTING = (240, 30, 30)
BEAM_MISS = (160, 160, 160)
VISITOR = (120, 60, 20)
INCIDENT = (255, 0, 120)
GLASS = (80, 200, 230)
BEACON = (200, 0, 200)
COVARIANCE = (30, 90, 230)
POSE_ERROR = (230, 30, 30)
# Particles: light for the least weight, dark for the most.
PARTICLE_LIGHT = (200, 215, 240)
PARTICLE_DARK = (10, 40, 140)

_CELL_CLASSES = [
    (map_pb2.CELL_VALUE_FREE, "free", (255, 255, 255)),
    (map_pb2.CELL_VALUE_OBSTACLE, "obstacle", (0, 0, 0)),
    (map_pb2.CELL_VALUE_SAFETY, "safety", (250, 230, 120)),
    (map_pb2.CELL_VALUE_LOCAL_OBSTACLE, "local obstacle", (230, 120, 20)),
    (map_pb2.CELL_VALUE_LOCAL_SAFETY, "local safety", (250, 200, 160)),
]

_SEVERITY_LEVEL = {
    common_pb2.SEVERITY_INFO: rr.TextLogLevel.INFO,
    common_pb2.SEVERITY_WARNING: rr.TextLogLevel.WARN,
    common_pb2.SEVERITY_ERROR: rr.TextLogLevel.ERROR,
}


@dataclass(frozen=True)
class Entry:
    """One thing to log: an archetype at an entity path, static or at the current time."""

    path: str
    archetype: Any
    static: bool = False


def _xy(p: common_pb2.Point2) -> tuple[float, float]:
    return (p.x_m, p.y_m)


def frames() -> list[Entry]:
    """The static frame tree: the map frame is y-up under the view's y-down root."""
    return [Entry(MAP, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)]


def obstacles(reply: map_pb2.ObstaclesReply) -> list[Entry]:
    """Map border, wall band, obstacle polygons (exhibits labelled with their id, glass
    cases in the glass colour) and the range beacons."""
    info = reply.info
    border = geo.rectangle(0.0, 0.0, info.width_m, info.height_m)
    wall = info.wall_m
    inner = geo.rectangle(wall, wall, info.width_m - wall, info.height_m - wall)
    strips: list[list[geo.Point]] = []
    colors: list[tuple[int, int, int]] = []
    labels: list[str] = []
    for obstacle in reply.obstacles:
        strips.append(geo.closed([_xy(p) for p in obstacle.polygon.points]))
        if obstacle.glass:
            colors.append(GLASS)
        elif obstacle.kind == map_pb2.OBSTACLE_KIND_EXHIBIT:
            colors.append(EXHIBIT)
        elif obstacle.kind == map_pb2.OBSTACLE_KIND_LOCAL:
            colors.append(LOCAL_OBSTACLE)
        else:
            colors.append(BLACK)
        labels.append(obstacle.polygon.id)
    return [
        Entry(f"{MAP}/bounds", rr.LineStrips2D([border, inner], colors=[BLACK, WALL], radii=0.02)),
        Entry(
            f"{MAP}/obstacles",
            rr.LineStrips2D(strips, colors=colors, labels=labels, radii=0.025, draw_order=20.0),
        ),
        Entry(
            f"{MAP}/beacons",
            rr.Points2D(
                [_xy(b.position) for b in reply.beacons],
                labels=[b.id for b in reply.beacons],
                radii=0.08,
                colors=BEACON,
                draw_order=60.0,
            ),
        ),
        Entry(f"{MAP}/info", rr.TextDocument(_map_info_text(info, len(reply.beacons)))),
    ]


def _map_info_text(info: map_pb2.MapInfo, beacons: int) -> str:
    return (
        f"map {info.id!r}: {info.width_m:.2f} x {info.height_m:.2f} m, wall {info.wall_m:.2f} m, "
        f"{beacons} beacon(s), version {info.version} ({info.source_path})"
    )


def inflated(reply: map_pb2.InflatedReply) -> list[Entry]:
    """Inflated obstacles (robot radius + safety; the seed's yellow) and the free bounds."""
    strips = [geo.closed([_xy(p) for p in poly.points]) for poly in reply.polygons]
    free = [geo.closed([_xy(p) for p in reply.free_bounds.points])]
    return [
        Entry(
            f"{MAP}/inflated",
            rr.LineStrips2D(strips, colors=INFLATED, radii=0.015, draw_order=10.0),
        ),
        Entry(
            f"{MAP}/free_bounds",
            rr.LineStrips2D(free, colors=INFLATED, radii=0.01, draw_order=10.0),
        ),
    ]


def grid(msg: map_pb2.Grid, path: str) -> list[Entry]:
    """An occupancy grid as a segmentation image placed at its origin, one cell per pixel.

    Raises ValueError naming the field when `cells` does not hold width x height bytes.
    """
    if msg.width == 0 or msg.height == 0:
        raise ValueError(
            f"grid at {path}: width and height must be > 0, got {msg.width}x{msg.height}"
        )
    if msg.cell_m <= 0.0:
        raise ValueError(f"grid at {path}: cell_m must be > 0, got {msg.cell_m}")
    if len(msg.cells) != msg.width * msg.height:
        raise ValueError(
            f"grid at {path}: cells holds {len(msg.cells)} bytes, "
            f"width x height = {msg.width}x{msg.height} = {msg.width * msg.height}"
        )
    # Row 0 is the lowest y; under the y-up map frame it lands at the bottom as it should.
    cells = np.frombuffer(msg.cells, dtype=np.uint8).reshape(msg.height, msg.width)
    return [
        Entry(path, rr.AnnotationContext(_CELL_CLASSES), static=True),
        Entry(
            path,
            rr.Transform3D(
                translation=[msg.origin_x_m, msg.origin_y_m, 0.0],
                scale=[msg.cell_m, msg.cell_m, 1.0],
            ),
        ),
        Entry(path, rr.SegmentationImage(cells, opacity=0.6, draw_order=-10.0)),
    ]


def pose(
    msg: common_pb2.Pose2D,
    *,
    robot_radius_m: float,
    sensor_radius_m: float,
    label: str | None = None,
) -> list[Entry]:
    """The robot (filled disc, with `label`), its heading (red arrow) and its sensor radius."""
    center = (msg.x_m, msg.y_m)
    return [
        Entry(
            f"{MAP}/robot/body",
            rr.Points2D(
                [center],
                radii=robot_radius_m,
                colors=ROBOT,
                labels=None if label is None else [label],
                draw_order=40.0,
            ),
        ),
        Entry(
            f"{MAP}/robot/heading",
            rr.Arrows2D(
                origins=[center],
                vectors=[geo.heading_vector(msg.yaw_rad, 1.5 * robot_radius_m)],
                colors=HEADING,
                radii=0.03,
                draw_order=41.0,
            ),
        ),
        Entry(
            f"{MAP}/robot/sensor_radius",
            rr.LineStrips2D([geo.circle(center, sensor_radius_m)], colors=ROBOT, radii=0.01),
        ),
    ]


def localized_pose(
    msg: localizer_pb2.LocalizedPose, *, robot_radius_m: float, sensor_radius_m: float
) -> list[Entry]:
    """The localizer's estimate: the robot as `pose` draws it, labelled with the mode, its
    2σ position ellipse and its 2σ yaw wedge (cleared when the covariance is empty).

    Raises ValueError when `covariance` holds neither 0 nor 9 values.
    """
    entries = pose(
        msg.pose,
        robot_radius_m=robot_radius_m,
        sensor_radius_m=sensor_radius_m,
        label=mode_name(msg.mode),
    )
    center = (msg.pose.x_m, msg.pose.y_m)
    cov = list(msg.covariance)
    if len(cov) not in (0, 9):
        raise ValueError(
            f"localizer/pose: covariance holds {len(cov)} values, 9 (3x3 row-major) expected"
        )
    ellipse: list[list[geo.Point]] = []
    spread: list[list[geo.Point]] = []
    if cov:
        ellipse.append(geo.covariance_ellipse(center, cov[0], cov[1], cov[4], sigmas=2.0))
        std_yaw = math.sqrt(max(cov[8], 0.0))
        spread.append(geo.wedge(center, msg.pose.yaw_rad, 2.0 * std_yaw, 2.5 * robot_radius_m))
    entries += [
        Entry(
            f"{MAP}/robot/covariance",
            rr.LineStrips2D(ellipse, colors=COVARIANCE, radii=0.012, draw_order=43.0),
        ),
        Entry(
            f"{MAP}/robot/yaw_spread",
            rr.LineStrips2D(spread, colors=HEADING, radii=0.008, draw_order=43.0),
        ),
    ]
    return entries


def mode_name(mode: int) -> str:
    """`LOCALIZER_MODE_TRACKING` -> `tracking`; unknown numbers as `mode 7`."""
    try:
        return localizer_pb2.LocalizerMode.Name(mode).removeprefix("LOCALIZER_MODE_").lower()
    except ValueError:
        return f"mode {mode}"


def pose_error(estimate: geo.Point, truth: geo.Point) -> list[Entry]:
    """The line from the estimate to the true pose, labelled and plotted with its length."""
    error_m = math.dist(estimate, truth)
    return [
        Entry(
            f"{MAP}/pose_error",
            rr.LineStrips2D(
                [[estimate, truth]],
                colors=POSE_ERROR,
                labels=[f"{100.0 * error_m:.0f} cm"],
                radii=0.01,
                draw_order=44.0,
            ),
        ),
        Entry("plots/localizer/error_m", rr.Scalars(error_m)),
    ]


def particles(msg: localizer_pb2.Particles) -> list[Entry]:
    """The localizer's particles as points, darker for more weight (relative to the heaviest).

    Raises ValueError when the parallel arrays differ in length.
    """
    n = len(msg.x_m)
    lengths = {"y_m": len(msg.y_m), "yaw_rad": len(msg.yaw_rad), "weight": len(msg.weight)}
    bad = {name: length for name, length in lengths.items() if length != n}
    if bad:
        raise ValueError(f"localizer/particles: x_m has {n} values, but {bad}")
    weights = np.asarray(msg.weight, dtype=np.float64)
    top = weights.max() if n else 0.0
    share = weights / top if top > 0.0 else np.zeros(n)
    light, dark = np.asarray(PARTICLE_LIGHT), np.asarray(PARTICLE_DARK)
    colors = (light + np.clip(share, 0.0, 1.0)[:, None] * (dark - light)).astype(np.uint8)
    return [
        Entry(
            f"{MAP}/particles",
            rr.Points2D(
                np.column_stack([msg.x_m, msg.y_m]) if n else np.zeros((0, 2)),
                radii=0.03,
                colors=colors,
                draw_order=38.0,
            ),
        )
    ]


def localizer_state(msg: localizer_pb2.LocalizerState) -> list[Entry]:
    """Mode and reason as a log line (changes only), the figures as the current document
    and the match plotted."""
    mode = mode_name(msg.mode)
    line = f"{mode}: {msg.reason}" if msg.reason else mode
    level = (
        rr.TextLogLevel.WARN
        if msg.mode == localizer_pb2.LOCALIZER_MODE_LOST
        else (rr.TextLogLevel.INFO)
    )
    figures = (
        f"localizer {mode} · match {msg.match:.2f} · {msg.particles} particles · "
        f"beams {msg.used_beams} used, {msg.skipped_beams} skipped · {msg.beacons} beacons"
    )
    if msg.reason:
        figures += f" · {msg.reason}"
    return [
        Entry("status/localizer", rr.TextLog(line, level=level)),
        Entry("now/localizer", rr.TextDocument(figures)),
        Entry("plots/localizer/match", rr.Scalars(msg.match)),
    ]


def true_pose(msg: common_pb2.Pose2D, *, robot_radius_m: float) -> list[Entry]:
    """The simulator's ground truth: an outline where the robot really is."""
    center = (msg.x_m, msg.y_m)
    return [
        Entry(
            f"{MAP}/true_pose",
            rr.LineStrips2D(
                [
                    geo.circle(center, robot_radius_m),
                    [center, geo.beam_end(center, msg.yaw_rad, 0.0, robot_radius_m)],
                ],
                colors=TRUE_POSE,
                radii=0.015,
                draw_order=42.0,
            ),
        )
    ]


#: No move: what is drawn as it came (map frame, or odom before the first localized pose).
IDENTITY = Rigid()


def range_scan(msg: base_pb2.RangeScan, to_map: Rigid = IDENTITY) -> list[Entry]:
    """One segment per range sensor, from the robot to its reading (hit) or its max range;
    the scan's `odom` pose is put on the map with `to_map`."""
    robot = to_map.apply(msg.pose.x_m, msg.pose.y_m)
    yaw = msg.pose.yaw_rad + to_map.yaw
    strips: list[list[geo.Point]] = []
    colors: list[tuple[int, int, int]] = []
    for reading in msg.readings:
        reach = reading.range_m if reading.hit else reading.max_range_m
        strips.append([robot, geo.beam_end(robot, yaw, reading.bearing_rad, reach)])
        colors.append(BEAM_HIT if reading.hit else BEAM_MISS)
    return [
        Entry(
            f"{MAP}/sensors/range",
            rr.LineStrips2D(strips, colors=colors, radii=0.006, draw_order=30.0),
        )
    ]


def safety_zones(
    msg: safety_pb2.SafetyMonitorState, x_m: float, y_m: float, yaw_rad: float
) -> list[Entry]:
    """The collision monitor's zones around the robot at (x, y, yaw), the one holding
    the robot in red, with what it does as a label."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    strips, colors, labels = [], [], []
    for zone in msg.zones:
        ring = [(x_m + c * p.x_m - s * p.y_m, y_m + s * p.x_m + c * p.y_m) for p in zone.polygon]
        strips.append([*ring, ring[0]])
        acting = msg.holding and zone.name == msg.zone
        colors.append(ZONE_ACTING if acting else ZONE_IDLE)
        labels.append(f"{zone.name}: holding at {msg.cap_m_s:.2f} m/s" if acting else "")
    return [
        Entry(
            f"{MAP}/robot/safety_zones",
            rr.LineStrips2D(strips, colors=colors, labels=labels, radii=0.008, draw_order=39.0),
        )
    ]


def sensed_obstacles(msg: base_pb2.SensedObstacles, to_map: Rigid = IDENTITY) -> list[Entry]:
    """What the sensing layer reports: discs of the given extent, put on the map (`to_map`)."""
    centers = [to_map.apply(*_xy(o.center)) for o in msg.obstacles]
    radii = [o.radius_m for o in msg.obstacles]
    return [
        Entry(
            f"{MAP}/sensors/obstacles",
            rr.Points2D(centers, radii=radii, colors=SENSED, draw_order=35.0),
        )
    ]


def global_path(msg: nav_pb2.Path) -> list[Entry]:
    """The global planner's path (green) and its waypoints."""
    points = [_xy(p) for p in msg.waypoints]
    text = (
        f"global path: {len(points)} waypoints, {msg.cost_m:.2f} m, "
        f"radius {msg.radius_m:.2f} m + safety {msg.safety_m:.2f} m"
    )
    return [
        Entry(
            f"{MAP}/paths/global",
            rr.LineStrips2D(
                [points] if len(points) >= 2 else [],
                colors=GLOBAL_PATH,
                radii=0.03,
                draw_order=25.0,
            ),
        ),
        Entry(
            f"{MAP}/paths/global_waypoints",
            rr.Points2D(points, radii=0.05, colors=GLOBAL_PATH, draw_order=25.0),
        ),
        Entry("status/planner", rr.TextLog(text, level=rr.TextLogLevel.INFO)),
    ]


def polyline(msg: nav_pb2.Polyline, *, path: str, color: tuple[int, int, int]) -> list[Entry]:
    """A polyline (the local path in red, the followed part in blue)."""
    points = [_xy(p) for p in msg.points]
    return [
        Entry(
            path,
            rr.LineStrips2D(
                [points] if len(points) >= 2 else [], colors=color, radii=0.025, draw_order=27.0
            ),
        )
    ]


def local_path(msg: nav_pb2.Polyline) -> list[Entry]:
    return polyline(msg, path=f"{MAP}/paths/local", color=LOCAL_PATH)


def followed(msg: nav_pb2.Polyline) -> list[Entry]:
    return polyline(msg, path=f"{MAP}/paths/followed", color=FOLLOWED)


def setpoints(msg: base_pb2.SetpointBatch, to_map: Rigid = IDENTITY) -> list[Entry]:
    """A setpoint batch: its points put on the map (`to_map`), each labelled with its max
    speed."""
    points = [to_map.apply(*_xy(s.point)) for s in msg.setpoints]
    labels = [f"{s.max_speed_m_s:.2f} m/s" for s in msg.setpoints]
    return [
        Entry(
            f"{MAP}/setpoints",
            rr.Points2D(
                points,
                radii=0.04,
                colors=SETPOINT,
                labels=labels,
                show_labels=False,
                draw_order=28.0,
            ),
        )
    ]


def world(msg: sim_pb2.World) -> list[Entry]:
    """The simulator's dynamic obstacles (visitors, carts...)."""
    return [
        Entry(
            f"{MAP}/sim/visitors",
            rr.Points2D(
                [_xy(v.position) for v in msg.visitors],
                radii=[v.radius_m for v in msg.visitors],
                labels=[v.kind for v in msg.visitors],
                colors=VISITOR,
                draw_order=36.0,
            ),
        )
    ]


def brain_state(msg: brain_pb2.BrainState) -> list[Entry]:
    """The brain's state and mode, as a log line and as the current-state document."""
    text = describe_brain_state(msg)
    return [
        Entry("status/brain", rr.TextLog(text, level=rr.TextLogLevel.INFO)),
        Entry("now/brain", rr.TextDocument(text)),
    ]


def describe_brain_state(msg: brain_pb2.BrainState) -> str:
    """One line: state, mode, tour and goal progress, detail."""
    mode = brain_pb2.Mode.Name(msg.mode).removeprefix("MODE_").lower() if msg.mode else "?"
    parts = [f"{msg.state or '?'} ({mode})"]
    if msg.tour_id:
        parts.append(f"tour {msg.tour_id}")
    if msg.current_goal_id:
        parts.append(f"goal {msg.current_goal_id} {msg.goal_index + 1}/{msg.goal_count}")
    if msg.detail:
        parts.append(msg.detail)
    return " · ".join(parts)


def local_status(msg: nav_pb2.LocalStatus) -> list[Entry]:
    """The local planner's state changes."""
    state = nav_pb2.LocalState.Name(msg.state).removeprefix("LOCAL_STATE_").lower()
    text = f"goal {msg.goal_id}: {state}"
    if msg.detail:
        text += f" · {msg.detail}"
    level = (
        rr.TextLogLevel.WARN if msg.state == nav_pb2.LOCAL_STATE_BLOCKED else rr.TextLogLevel.INFO
    )
    return [Entry("status/local_planner", rr.TextLog(text, level=level))]


def incident(msg: common_pb2.Incident) -> list[Entry]:
    """An incident: a log line at its severity and, when it has a place, a marker there."""
    level = _SEVERITY_LEVEL.get(msg.severity, rr.TextLogLevel.WARN)
    text = f"[{msg.source or '?'}] {msg.kind}: {msg.detail}"
    entries = [Entry("status/incidents", rr.TextLog(text, level=level))]
    if msg.HasField("where"):
        entries.append(
            Entry(
                f"{MAP}/incidents",
                rr.Points2D(
                    [_xy(msg.where)],
                    radii=0.08,
                    colors=INCIDENT,
                    labels=[msg.kind],
                    draw_order=70.0,
                ),
            )
        )
    return entries


def sound_started(msg: sound_pb2.SoundStarted) -> list[Entry]:
    text = f"playing {msg.sound_id} ({msg.duration_s:.1f} s)"
    return [
        Entry("status/sound", rr.TextLog(text, level=rr.TextLogLevel.INFO)),
        Entry("now/sound", rr.TextDocument(text)),
    ]


def sound_finished(msg: sound_pb2.SoundFinished) -> list[Entry]:
    text = f"{'stopped' if msg.stopped else 'finished'} {msg.sound_id}"
    return [
        Entry("status/sound", rr.TextLog(text, level=rr.TextLogLevel.INFO)),
        Entry("now/sound", rr.TextDocument("silent")),
    ]


def battery(msg: base_pb2.Battery) -> list[Entry]:
    """State of charge (0..1) plotted; charge, voltage and charging as the current text."""
    text = f"battery {100.0 * msg.fraction:.0f} % · {msg.voltage_v:.2f} V"
    if msg.charging:
        text += " · charging"
    return [
        Entry("plots/battery/fraction", rr.Scalars(msg.fraction)),
        Entry("now/battery", rr.TextDocument(text)),
    ]


def sim_stats(msg: sim_pb2.SimStats) -> list[Entry]:
    return [
        Entry("plots/sim/collisions", rr.Scalars(float(msg.collisions))),
        Entry("plots/sim/min_clearance_m", rr.Scalars(msg.min_clearance_m)),
    ]


def safety_state(msg: map_pb2.SafetyState) -> list[Entry]:
    """Global and local safety distances over time (they shrink when the planners reduce them)."""
    return [
        Entry("plots/safety/global_m", rr.Scalars(msg.global_safety_m)),
        Entry("plots/safety/local_m", rr.Scalars(msg.local_safety_m)),
    ]


def map_changed(msg: map_pb2.MapChanged) -> list[Entry]:
    # No version in the line: a run of identical reasons (local obstacles, ~2 Hz) is one line.
    text = f"map {msg.info.id}: {msg.reason}"
    return [Entry("status/map", rr.TextLog(text, level=rr.TextLogLevel.INFO))]
