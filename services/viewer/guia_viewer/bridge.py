"""The bridge: which key is drawn how, throttled, on the mesh-clock timeline.

`Bridge` owns a Rerun recording stream and turns (key, message) into logged
archetypes through the pure functions of `scene`. It knows nothing of Zenoh:
`main` subscribes each key of `STREAMS` and hands samples to `Bridge.handle`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import rerun as rr
import rerun.blueprint as rrb
from guia.base.v1 import base_pb2, safety_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import keys
from guia_mesh.frames import MapFromOdom, Rigid

from guia_viewer import geometry as geo
from guia_viewer import scene
from guia_viewer.scene import Entry
from guia_viewer.throttle import Throttle

TIMELINE = "mesh_clock"

#: Text logs of states: a line only when the text changes.
_CHANGES_ONLY = frozenset(
    {"status/brain", "status/local_planner", "status/map", "status/localizer"}
)


@dataclass(frozen=True)
class Stream:
    """One subscribed key: its message, how it is drawn, its rate limit, its detail level."""

    key: str
    message: type
    #: Name of the rate parameter (`<rate>_rate_hz`), or None for events (never throttled).
    rate: str | None = None
    #: Drawn only with `show_all` (the seed's `mostrar_todo`).
    detail: bool = False
    #: Class of the mesh subscription: "stream" (keep-last) or "event" (every sample).
    qos: str = "event"


STREAMS: tuple[Stream, ...] = (
    Stream(keys.LOCALIZER_POSE, localizer_pb2.LocalizedPose, rate="pose", qos="stream"),
    Stream(keys.LOCALIZER_STATE, localizer_pb2.LocalizerState),
    Stream(keys.LOCALIZER_PARTICLES, localizer_pb2.Particles, rate="particles", qos="stream"),
    Stream(keys.SIM_TRUE_POSE, common_pb2.Pose2D, rate="true_pose", qos="stream"),
    Stream(keys.BASE_BATTERY, base_pb2.Battery, rate="battery", qos="stream"),
    Stream(keys.BASE_SETPOINTS, base_pb2.SetpointBatch, detail=True),
    Stream(keys.SENSORS_RANGE, base_pb2.RangeScan, rate="range", detail=True, qos="stream"),
    Stream(
        keys.SENSORS_OBSTACLES,
        base_pb2.SensedObstacles,
        rate="obstacles",
        detail=True,
        qos="stream",
    ),
    Stream(keys.GLOBAL_PLANNER_PATH, nav_pb2.Path),
    Stream(keys.LOCAL_PLANNER_PATH, nav_pb2.Polyline, rate="local_path", qos="stream"),
    Stream(keys.LOCAL_PLANNER_FOLLOWED, nav_pb2.Polyline, rate="local_path", qos="stream"),
    Stream(keys.LOCAL_PLANNER_GRID, map_pb2.Grid, rate="local_grid", detail=True, qos="stream"),
    Stream(keys.LOCAL_PLANNER_STATUS, nav_pb2.LocalStatus),
    Stream(keys.BRAIN_STATE, brain_pb2.BrainState),
    Stream(keys.INCIDENTS, common_pb2.Incident),
    Stream(keys.SAFETY_MONITOR, safety_pb2.SafetyMonitorState),
    Stream(keys.SOUND_STARTED, sound_pb2.SoundStarted),
    Stream(keys.SOUND_FINISHED, sound_pb2.SoundFinished),
    Stream(keys.MAP_CHANGED, map_pb2.MapChanged),
    Stream(keys.MAP_SAFETY_STATE, map_pb2.SafetyState),
    Stream(keys.SIM_WORLD, sim_pb2.World, rate="world", detail=True, qos="stream"),
    Stream(keys.SIM_STATS, sim_pb2.SimStats, rate="stats", qos="stream"),
)

#: Default rate limits (Hz) of the throttled streams; 0 = unlimited.
DEFAULT_RATES_HZ: dict[str, float] = {
    "pose": 10.0,
    "particles": 2.0,
    "true_pose": 5.0,
    "battery": 1.0,
    "range": 5.0,
    "obstacles": 5.0,
    "local_path": 5.0,
    "local_grid": 1.0,
    "world": 5.0,
    "stats": 1.0,
}


def blueprint() -> rrb.Blueprint:
    """The layout: the map large on the left; state, incidents, sound and plots on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/world", name="Map"),
            rrb.Vertical(
                rrb.TextDocumentView(origin="/now/brain", name="Brain"),
                rrb.TextDocumentView(origin="/now/localizer", name="Localizer"),
                rrb.Horizontal(
                    rrb.TextDocumentView(origin="/now/battery", name="Battery"),
                    rrb.TextDocumentView(origin="/now/sound", name="Sound"),
                ),
                rrb.TextLogView(origin="/status", name="Events"),
                rrb.TimeSeriesView(origin="/plots", name="Battery, safety, sim"),
                row_shares=[1, 1, 1, 3, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="following"),
        collapse_panels=True,
    )


class Bridge:
    """Logs mesh messages into one Rerun recording stream; thread-safe."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        *,
        robot_radius_m: float,
        sensor_radius_m: float,
        show_all: bool = True,
        rates_hz: dict[str, float] | None = None,
        now_mesh_s: Callable[[], float] = time.monotonic,
        now_wall_s: Callable[[], float] = time.monotonic,
        wall_clock: bool = False,
    ) -> None:
        self.rec = rec
        self.show_all = show_all
        self.throttle = Throttle(rates_by_key(DEFAULT_RATES_HZ if rates_hz is None else rates_hz))
        self._last_content: dict[str, bytes] = {}
        self._now_mesh_s = now_mesh_s
        self._now_wall_s = now_wall_s
        # Wall clock: epoch seconds, shown as dates; sim clock: seconds since the sim started.
        self._wall_clock = wall_clock
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)  # a sample was held back, or close()
        self._closed = False
        self.logged: dict[str, int] = {}
        self.failed = 0
        self._streams = {s.key: s for s in STREAMS}
        self._annotated: set[str] = set()
        self._last_text: dict[str, str] = {}
        # The map-from-odom transform of the latest `localizer/pose` (none before one):
        # what the base reports in its `odom` frame is drawn on the map through it.
        self.map_from_odom = MapFromOdom()
        # The last estimate and true pose drawn, for the error line between them.
        self._estimate: geo.Point | None = None
        self._truth: geo.Point | None = None
        self._estimate_yaw = 0.0
        self._safety_state: safety_pb2.SafetyMonitorState | None = None
        self._draw_estimate = partial(
            scene.localized_pose, robot_radius_m=robot_radius_m, sensor_radius_m=sensor_radius_m
        )
        self._draw_truth = partial(scene.true_pose, robot_radius_m=robot_radius_m)
        self._draw: dict[str, Callable[[Any], list[Entry]]] = {
            keys.LOCALIZER_POSE: self._localized_pose,
            keys.LOCALIZER_STATE: scene.localizer_state,
            keys.LOCALIZER_PARTICLES: scene.particles,
            keys.SIM_TRUE_POSE: self._true_pose,
            keys.BASE_BATTERY: scene.battery,
            keys.BASE_SETPOINTS: lambda m: scene.setpoints(m, self._to_map(m.frame)),
            keys.SENSORS_RANGE: lambda m: scene.range_scan(m, self._to_map(m.pose.frame)),
            keys.SENSORS_OBSTACLES: lambda m: scene.sensed_obstacles(m, self._to_map(m.frame)),
            keys.GLOBAL_PLANNER_PATH: scene.global_path,
            keys.LOCAL_PLANNER_PATH: scene.local_path,
            keys.LOCAL_PLANNER_FOLLOWED: scene.followed,
            keys.LOCAL_PLANNER_GRID: partial(scene.grid, path=f"{scene.MAP}/local_grid"),
            keys.LOCAL_PLANNER_STATUS: scene.local_status,
            keys.BRAIN_STATE: scene.brain_state,
            "incidents": scene.incident,
            keys.SOUND_STARTED: scene.sound_started,
            keys.SOUND_FINISHED: scene.sound_finished,
            keys.MAP_CHANGED: scene.map_changed,
            keys.MAP_SAFETY_STATE: scene.safety_state,
            keys.SIM_WORLD: scene.world,
            keys.SIM_STATS: scene.sim_stats,
            keys.SAFETY_MONITOR: self._safety,
        }
        self.rec.send_blueprint(blueprint())
        self._log(scene.frames(), stamp_s=None)

    def streams(self) -> list[Stream]:
        """The streams to subscribe (detail streams only with `show_all`)."""
        return [s for s in STREAMS if self.show_all or not s.detail]

    def handle(self, key: str, msg: Any) -> None:
        """Draw one message that arrived on `key` (rate-limited when the stream has a rate).

        A stream sample that says what the last one drawn said (a robot standing
        still) is not drawn again: the recording keeps showing it, and an idle
        robot costs the viewer nothing.
        """
        stream = self._streams[key]
        stamp_s = self._stamp(msg)
        with self._lock:
            if key == keys.LOCALIZER_POSE:
                # Every pose moves the odom frame, drawn or throttled.
                self.map_from_odom.update(msg)
            if stream.rate is not None:
                content = _without_stamps(msg)
                if self._last_content.get(key) == content:
                    return
                self._last_content[key] = content
                if self.throttle.offer(key, (msg, stamp_s), self._now_wall_s()) is None:
                    self._wake.notify()  # held back: `flush_held` logs it when its period is up
                    return
            self._draw_and_log(key, msg, stamp_s)

    def tick(self) -> None:
        """Log the pending samples of throttled streams whose period has elapsed."""
        with self._lock:
            self._log_due()

    def flush_held(self) -> None:
        """Until `close()`: log each held-back sample as soon as its period is up.

        Sleeps while nothing is held back (no polling): an idle robot sends
        nothing new, so the viewer does nothing.
        """
        with self._wake:
            while not self._closed:
                due = self.throttle.next_due_s()
                left = None if due is None else due - self._now_wall_s()
                if left is None or left > 0:
                    self._wake.wait(left)
                    continue
                self._log_due()

    def close(self) -> None:
        """Stop `flush_held`."""
        with self._wake:
            self._closed = True
            self._wake.notify_all()

    def _log_due(self) -> None:
        for key, (msg, stamp_s) in self.throttle.due(self._now_wall_s()):
            self._draw_and_log(key, msg, stamp_s)

    def log_map(self, entries: list[Entry]) -> None:
        """Log what the map queries returned (obstacles, inflated, grid) at the current time."""
        with self._lock:
            self._log(entries, stamp_s=self._now_mesh_s())

    def _draw_and_log(self, key: str, msg: Any, stamp_s: float) -> None:
        try:
            entries = self._draw[key](msg)
        except ValueError as exc:
            self.failed += 1
            entries = [
                Entry(
                    "status/viewer",
                    rr.TextLog(f"cannot draw {key}: {exc}", level=rr.TextLogLevel.WARN),
                )
            ]
        self._log(entries, stamp_s=stamp_s)
        self.logged[key] = self.logged.get(key, 0) + 1

    def _to_map(self, frame: str) -> Rigid:
        """How to draw a thing the base reported: `map` as is, `odom` (the bases' frame,
        also taken for an empty one on these keys) through the latest transform; before
        the first `localizer/pose`, odom as the map."""
        transform = self.map_from_odom.transform
        return scene.IDENTITY if frame == "map" or transform is None else transform

    def _localized_pose(self, msg: localizer_pb2.LocalizedPose) -> list[Entry]:
        entries = self._draw_estimate(msg)
        self._estimate = (msg.pose.x_m, msg.pose.y_m)
        self._estimate_yaw = msg.pose.yaw_rad
        if self._safety_state is not None:
            entries += scene.safety_zones(self._safety_state, *self._estimate, msg.pose.yaw_rad)
        if self._truth is not None:
            entries += scene.pose_error(self._estimate, self._truth)
        return entries

    def _safety(self, msg: safety_pb2.SafetyMonitorState) -> list[Entry]:
        """The monitor's zones, drawn around the estimate (again with each estimate)."""
        self._safety_state = msg
        if self._estimate is None:
            return []
        return scene.safety_zones(msg, *self._estimate, self._estimate_yaw)

    def _true_pose(self, msg: common_pb2.Pose2D) -> list[Entry]:
        entries = self._draw_truth(msg)
        self._truth = (msg.x_m, msg.y_m)
        if self._estimate is not None:
            entries += scene.pose_error(self._estimate, self._truth)
        return entries

    def _stamp(self, msg: Any) -> float:
        stamp = getattr(msg, "stamp_s", 0.0)
        return stamp if stamp > 0.0 else self._now_mesh_s()

    def _log(self, entries: list[Entry], *, stamp_s: float | None) -> None:
        if stamp_s is not None:
            if self._wall_clock:
                self.rec.set_time(TIMELINE, timestamp=stamp_s)
            else:
                self.rec.set_time(TIMELINE, duration=stamp_s)
        for entry in entries:
            if isinstance(entry.archetype, rr.TextLog) and entry.path in _CHANGES_ONLY:
                # A state republished unchanged is not an event: the log shows changes.
                batch = entry.archetype.text
                text = str(batch.as_arrow_array()[0]) if batch is not None else ""
                if self._last_text.get(entry.path) == text:
                    continue
                self._last_text[entry.path] = text
            if isinstance(entry.archetype, rr.AnnotationContext):
                # The cell classes never change: once per entity, not with every grid.
                if entry.path in self._annotated:
                    continue
                self._annotated.add(entry.path)
            self.rec.log(entry.path, entry.archetype, static=entry.static)


def rates_by_key(rates_hz: dict[str, float]) -> dict[str, float]:
    """Rate per key from rate per stream name (`local_path` covers path and followed).

    Raises ValueError naming an unknown stream name.
    """
    known = {s.rate for s in STREAMS if s.rate is not None}
    unknown = sorted(set(rates_hz) - known)
    if unknown:
        raise ValueError(f"unknown rate stream(s) {unknown}; known: {sorted(known)}")
    return {s.key: rates_hz.get(s.rate, 0.0) for s in STREAMS if s.rate is not None}


def _without_stamps(msg: Any) -> bytes:
    """The message's bytes with its time stamps (top level and one level down) cleared."""
    copy = type(msg)()
    copy.CopyFrom(msg)
    for field, value in copy.ListFields():
        if field.name == "stamp_s":
            copy.ClearField("stamp_s")
        elif field.message_type is not None and not field.is_repeated and hasattr(value, "stamp_s"):
            value.stamp_s = 0.0
    return copy.SerializeToString(deterministic=True)
