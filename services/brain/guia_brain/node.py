"""The brain's mesh adapter: protobuf in and out, `Ports` for the core.

Every callback (Zenoh threads, liveliness, the clock) only queues an event; one
worker thread runs the core, so the core is single-threaded and may make blocking
queries (tour, plan, safety) without holding a Zenoh callback. After each event
the worker saves the core's progress to the progress file when it changed
(`progress_file.py`: atomic), and refreshes it every `PROGRESS_REFRESH_S` while
a tour runs, so its age is the time since the brain was last alive.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2
from guia.timer.v1 import timer_pb2
from guia_mesh import EVENT, STREAM, MeshError, Node, keys
from guia_mesh.frames import MapFromOdom

from . import progress_file
from .config import BrainConfig
from .core import Brain, Command
from .machine import Machine
from .ports import PLAN_OK, PlanOutcome, PortError, StateReport, Tour
from .safety import Obstacle
from .tour import TourGoal

# At start the brain waits this long (wall s) for the mesh clock (a sim clock's first message).
CLOCK_WAIT_S = 10.0

_SEVERITY = {
    "info": common_pb2.SEVERITY_INFO,
    "warning": common_pb2.SEVERITY_WARNING,
    "error": common_pb2.SEVERITY_ERROR,
}
_PREEMPT = {
    "user_takeover": nav_pb2.PREEMPT_REASON_USER_TAKEOVER,
    "stop": nav_pb2.PREEMPT_REASON_STOP,
    "charge": nav_pb2.PREEMPT_REASON_CHARGE,
    "new_goal": nav_pb2.PREEMPT_REASON_NEW_GOAL,
}
_LOCAL_STATES = {
    nav_pb2.LOCAL_STATE_IDLE: "idle",
    nav_pb2.LOCAL_STATE_FOLLOWING: "following",
    nav_pb2.LOCAL_STATE_DODGING: "dodging",
    nav_pb2.LOCAL_STATE_REPLANNING: "replanning",
    nav_pb2.LOCAL_STATE_ARRIVED: "arrived",
    nav_pb2.LOCAL_STATE_BLOCKED: "blocked",
    nav_pb2.LOCAL_STATE_STOPPED: "stopped",
}


# localizer.v1.LocalizerMode <-> the core's plain names.
_MODES = {
    "tracking": localizer_pb2.LOCALIZER_MODE_TRACKING,
    "lost": localizer_pb2.LOCALIZER_MODE_LOST,
    "relocalizing": localizer_pb2.LOCALIZER_MODE_RELOCALIZING,
    "odometry": localizer_pb2.LOCALIZER_MODE_ODOMETRY,
}
_MODE_NAMES = {v: k for k, v in _MODES.items()}

# While a tour runs, the progress file is written again this often (wall s) even
# with nothing new, so that its age says how long ago the brain was alive.
PROGRESS_REFRESH_S = 10.0


def move_name(move: int) -> str:
    """base.v1.TeleopMove -> "forward", ... ("" for UNSPECIFIED or unknown)."""
    if move == base_pb2.TELEOP_MOVE_UNSPECIFIED:
        return ""
    try:
        return base_pb2.TeleopMove.Name(move).removeprefix("TELEOP_MOVE_").lower()
    except ValueError:
        return ""


def command_from_proto(msg: brain_pb2.Command) -> Command:
    kind = msg.WhichOneof("command") or ""
    cmd = Command(msg.console_id, msg.seq, kind, stamp_s=msg.stamp_s)
    if kind == "set_mode":
        if msg.set_mode.mode == brain_pb2.MODE_UNSPECIFIED:
            cmd.kind = "bad_mode"
        cmd.user_mode = msg.set_mode.mode == brain_pb2.MODE_USER
    elif kind == "set_pose":
        if msg.set_pose.HasField("pose"):
            p = msg.set_pose.pose
            cmd.pose = (p.x_m, p.y_m, p.yaw_rad)
    elif kind == "start_guide":
        cmd.tour_path = msg.start_guide.tour_path
    elif kind == "start_presentation":
        cmd.name = msg.start_presentation.name
    elif kind == "navigate_to":
        if msg.navigate_to.HasField("goal"):
            cmd.goal = (msg.navigate_to.goal.x_m, msg.navigate_to.goal.y_m)
        cmd.use_map = msg.navigate_to.use_map
    elif kind == "stop":
        cmd.reason = msg.stop.reason
    elif kind == "teleop":
        cmd.move = move_name(msg.teleop.move) or f"unspecified ({msg.teleop.move})"
        cmd.speed_fraction = msg.teleop.speed_fraction or 1.0
    elif not kind:
        cmd.kind = "empty"
    return cmd


def tour_from_proto(tour: map_pb2.Tour) -> Tour:
    return Tour(
        tour.id,
        [
            TourGoal(
                g.id,
                g.position.x_m,
                g.position.y_m,
                g.sound_id,
                g.kind,
                g.action_time_s,
                g.leave_time_s,
            )
            for g in tour.goals
        ],
    )


def path_to_proto(plan: PlanOutcome) -> nav_pb2.Path:
    """The global planner's path again, from the plain outcome the core held."""
    msg = nav_pb2.Path(
        cost_m=plan.cost_m, safety_m=plan.safety_m, radius_m=plan.radius_m, frame=plan.frame
    )
    for x_m, y_m in plan.waypoints:
        msg.waypoints.add(x_m=x_m, y_m=y_m)
    return msg


def state_to_proto(r: StateReport, stamp_s: float) -> brain_pb2.BrainState:
    msg = brain_pb2.BrainState(
        state=r.state,
        mode=brain_pb2.MODE_USER if r.user_mode else brain_pb2.MODE_AUTOMATIC,
        tour_id=r.tour_id,
        current_goal_id=r.goal_id,
        goal_index=r.goal_index,
        goal_count=r.goal_count,
        detail=r.detail,
        stamp_s=stamp_s,
        tour_finished=r.tour_finished,
        tour_completed=r.tour_completed,
        localization=_MODES.get(r.localization, localizer_pb2.LOCALIZER_MODE_UNSPECIFIED),
        missing_services=r.missing_services,
    )
    for rec in r.records:
        msg.goals.add(
            id=rec.id,
            status=rec.status,
            arrived_s=rec.arrived_s or 0.0,
            action_started_s=rec.action_started_s or 0.0,
            action_s=rec.action_s or 0.0,
            left_s=rec.left_s or 0.0,
        )
    return msg


class MeshPorts:
    """`Ports` over the mesh."""

    def __init__(self, node: Node, *, query_timeout_s: float, use_sensors: bool) -> None:
        self.node = node
        self.query_timeout_s = query_timeout_s
        self.use_sensors = use_sensors
        self._plan_id = 0
        self._global_safety_m: float | None = None
        self._last_state: StateReport | None = None
        pub = node.publisher
        self.state_pub = pub(keys.BRAIN_STATE, brain_pb2.BrainState, EVENT)
        self.ack_pub = pub(keys.BRAIN_COMMAND_ACK, brain_pb2.CommandAck, EVENT)
        self.preempt_pub = pub(keys.BRAIN_PREEMPT, nav_pb2.Preempt, EVENT)
        self.goal_pub = pub(keys.LOCAL_PLANNER_GOAL, nav_pb2.NavGoal, EVENT)
        self.teleop_pub = pub(keys.BASE_TELEOP, base_pb2.TeleopCommand, EVENT)
        self.stop_pub = pub(keys.BASE_STOP, base_pb2.StopCommand, EVENT)
        self.initialize_pub = pub(keys.LOCALIZER_INITIALIZE, localizer_pb2.Initialize, EVENT)
        self.play_pub = pub(keys.SOUND_PLAY, sound_pb2.SoundRequest, EVENT)
        self.sound_stop_pub = pub(keys.SOUND_STOP, sound_pb2.SoundStop, EVENT)
        self.timer_pub = pub(keys.TIMER_REQUEST, timer_pb2.TimerRequest, EVENT)
        self.timer_cancel_pub = pub(keys.TIMER_CANCEL, timer_pb2.TimerCancel, EVENT)

    def now(self) -> float:
        return self.node.clock.now()

    def log(self, message: str) -> None:
        self.node.log.info(message)

    def publish_state(self, report: StateReport) -> None:
        self._last_state = report
        self.state_pub.put(state_to_proto(report, self.now()))

    def republish_state_every(self, period_s: float) -> None:
        """Publish the current state again every `period_s` (mesh time), so that a
        console or viewer that joins late shows it without waiting for a transition."""

        def beat() -> None:
            if self._last_state is not None:
                self.state_pub.put(state_to_proto(self._last_state, self.now()))
            if not self.node.stopping:
                self.node.clock.call_later(period_s, beat)

        self.node.clock.call_later(period_s, beat)

    def ack(self, console_id: str, seq: int, accepted: bool, reason: str, code: int) -> None:
        msg = brain_pb2.CommandAck(console_id=console_id, seq=seq, accepted=accepted, reason=reason)
        if code:
            msg.error.code, msg.error.reason = code, reason
        if not accepted:
            self.node.log.info("command refused", console=console_id, seq=seq, reason=reason)
        self.ack_pub.put(msg)

    def incident(self, kind: str, detail: str, *, severity: str, where: Any, code: int) -> None:
        self.node.incident(kind, detail, severity=_SEVERITY[severity], where=where, code=code)

    def fetch_tour(self, path: str) -> Tour:
        try:
            reply = self.node.query(
                keys.MAP_TOUR,
                map_pb2.TourRequest(path=path),
                map_pb2.TourReply,
                timeout_s=self.query_timeout_s,
            )
        except MeshError as err:
            raise PortError(str(err)) from err
        if reply.error.code:
            raise PortError(f"map/tour: {reply.error.reason} (code {reply.error.code})")
        return tour_from_proto(reply.tour)

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> PlanOutcome:
        self._plan_id += 1
        req = nav_pb2.PlanRequest(request_id=self._plan_id, requester="brain")
        req.start.x_m, req.start.y_m = start
        req.goal.x_m, req.goal.y_m = goal
        try:
            res = self.node.query(
                keys.GLOBAL_PLANNER_PLAN, req, nav_pb2.PlanResult, timeout_s=self.query_timeout_s
            )
        except MeshError as err:
            raise PortError(str(err)) from err
        status = nav_pb2.PlanStatus.Name(res.status).removeprefix("PLAN_STATUS_").lower()
        if status == PLAN_OK:
            path = res.path
            return PlanOutcome(
                PLAN_OK,
                [(p.x_m, p.y_m) for p in path.waypoints],
                path.cost_m,
                safety_m=path.safety_m,
                radius_m=path.radius_m,
                frame=path.frame,
                planned=True,
            )
        return PlanOutcome(status, reason=res.error.reason)

    def _safety(self, change: int, percent: int) -> map_pb2.SafetyState:
        req = map_pb2.SafetyRequest(
            scope=map_pb2.SAFETY_SCOPE_GLOBAL, change=change, percent=percent
        )
        try:
            return self.node.query(
                keys.MAP_SAFETY, req, map_pb2.SafetyState, timeout_s=self.query_timeout_s
            )
        except MeshError as err:
            raise PortError(str(err)) from err

    def reduce_safety(self, percent: int) -> bool:
        """True when the global safety distance went down (even if clamped at the minimum)."""
        state = self._safety(map_pb2.SAFETY_CHANGE_REDUCE, percent)
        if state.error.code:
            self.node.log.warning("map/safety refused a reduction", reason=state.error.reason)
            return False
        before = self._global_safety_m
        self._global_safety_m = state.global_safety_m
        self.node.log.info(
            "reduced the global safety distance", to_m=state.global_safety_m, clamped=state.clamped
        )
        return before is None or state.global_safety_m < before - 1e-9

    def restore_safety(self) -> None:
        state = self._safety(map_pb2.SAFETY_CHANGE_RESTORE, 0)
        self._global_safety_m = state.global_safety_m

    def send_goal(
        self, goal_id: int, goal: tuple[float, float], plan: PlanOutcome | None, margin_m: float
    ) -> None:
        msg = nav_pb2.NavGoal(goal_id=goal_id, use_sensors=self.use_sensors, goal_margin_m=margin_m)
        msg.goal.x_m, msg.goal.y_m = goal
        if plan is not None and plan.planned:
            msg.path.CopyFrom(path_to_proto(plan))
        self.goal_pub.put(msg)

    def preempt(self, reason: str, detail: str) -> None:
        self.preempt_pub.put(
            nav_pb2.Preempt(
                reason=_PREEMPT.get(reason, nav_pb2.PREEMPT_REASON_STOP),
                detail=detail,
                stamp_s=self.now(),
            )
        )

    def stop_base(self, reason: str) -> None:
        self.stop_pub.put(base_pb2.StopCommand(reason=reason, stamp_s=self.now()))

    def teleop(self, move: str, speed_fraction: float) -> None:
        value = base_pb2.TeleopMove.Value("TELEOP_MOVE_" + move.upper())
        self.teleop_pub.put(
            base_pb2.TeleopCommand(
                move=value, speed_fraction=speed_fraction, stamp_s=self.now(), source="brain"
            )
        )

    def set_pose(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """The operator's pose: the localizer starts again around it."""
        now = self.now()
        msg = localizer_pb2.Initialize(source="brain", stamp_s=now)
        msg.pose.CopyFrom(
            common_pb2.Pose2D(x_m=x_m, y_m=y_m, yaw_rad=yaw_rad, stamp_s=now, frame="map")
        )
        self.initialize_pub.put(msg)

    def relocalize(self, source: str) -> None:
        """Global localization: particles over the whole free space."""
        self.initialize_pub.put(
            localizer_pb2.Initialize(**{"global": True}, source=source, stamp_s=self.now())
        )

    def play_sound(self, request_id: int, sound_id: str) -> None:
        self.play_pub.put(
            sound_pb2.SoundRequest(request_id=request_id, sound_id=sound_id, requester="brain")
        )

    def stop_sound(self, reason: str) -> None:
        self.sound_stop_pub.put(sound_pb2.SoundStop(reason=reason))

    def set_alarm(self, timer_id: str, period_s: float, count: int) -> None:
        self.timer_pub.put(
            timer_pb2.TimerRequest(
                timer_id=timer_id,
                requester="brain",
                period_s=period_s,
                count=count,
                reply_key=keys.BRAIN_ALARM,
            )
        )

    def cancel_alarm(self, timer_id: str) -> None:
        self.timer_cancel_pub.put(timer_pb2.TimerCancel(timer_id=timer_id, requester="brain"))


_NOTHING_YET = object()


class BrainNode:
    """Wires the core to the mesh; `run()` blocks until SIGINT/SIGTERM."""

    def __init__(
        self,
        node: Node,
        cfg: BrainConfig,
        *,
        machine: Machine | None = None,
        query_timeout_s: float = 3.0,
        use_sensors: bool = True,
        progress_path: Path | None = None,
    ) -> None:
        self.node = node
        self.ports = MeshPorts(node, query_timeout_s=query_timeout_s, use_sensors=use_sensors)
        self._events: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self.brain = Brain(cfg, self.ports, machine)
        self._worker = threading.Thread(target=self._work, name="brain", daemon=True)
        self.progress_path = progress_path
        self._saved: object = _NOTHING_YET
        self._saved_wall_s = 0.0
        self._save_error = ""
        # Read before anything can write it; the first event of the worker.
        saved, read_error = (
            progress_file.read(progress_path) if progress_path is not None else (None, "")
        )
        robot_id = node.robot_id
        self._events.put(lambda: self.brain.on_start(saved, time.time(), robot_id, read_error))
        sub = node.subscribe
        sub(keys.BRAIN_COMMAND, brain_pb2.Command, self._queue(self._command), qos=EVENT)
        self.frames = MapFromOdom()
        sub(
            keys.LOCALIZER_POSE,
            localizer_pb2.LocalizedPose,
            self._queue(self._pose),
            qos=STREAM,
        )
        sub(
            keys.LOCALIZER_STATE,
            localizer_pb2.LocalizerState,
            self._queue(self._localizer_state),
            qos=EVENT,
        )
        sub(
            keys.SENSORS_OBSTACLES,
            base_pb2.SensedObstacles,
            self._queue(self._obstacles),
            qos=STREAM,
        )
        sub(keys.LOCAL_PLANNER_STATUS, nav_pb2.LocalStatus, self._queue(self._status), qos=EVENT)
        sub(keys.SOUND_DURATION, sound_pb2.SoundDuration, self._queue(self._duration), qos=EVENT)
        sub(keys.BRAIN_ALARM, timer_pb2.TimerAlarm, self._queue(self._alarm), qos=EVENT)
        sub(keys.BASE_BATTERY, base_pb2.Battery, self._queue(self._battery), qos=STREAM)
        sub(keys.BASE_BUMPERS, base_pb2.Bumpers, self._queue(self._bumpers), qos=EVENT)
        sub(keys.INCIDENTS, common_pb2.Incident, self._incident, qos=EVENT)
        node.watch_alive(self._alive)

    def _queue(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        return lambda msg: self._events.put(lambda: handler(msg))

    def _work(self) -> None:
        while (event := self._events.get()) is not None:
            try:
                event()
            except Exception as exc:  # a bug in one event must not kill the brain
                self.node.log.error("event failed", error=f"{type(exc).__name__}: {exc}")
                import traceback

                traceback.print_exception(exc)
            self._save_progress()

    def _save_progress(self) -> None:
        """The core's progress to the file when it changed (or is due a refresh)."""
        path = self.progress_path
        if path is None or self.brain.resume_pending:
            return  # a resume still waiting keeps the file as it was read
        snap = self.brain.progress()
        now = time.time()
        due = snap is not None and now - self._saved_wall_s >= PROGRESS_REFRESH_S
        if snap == self._saved and not due:
            return
        try:
            if snap is None:
                progress_file.clear(path)
            else:
                progress_file.write(
                    path, {**snap, "robot_id": self.node.robot_id, "saved_wall_s": now}
                )
        except OSError as err:
            if str(err) != self._save_error:  # once per kind of failure, not per event
                self._save_error = str(err)
                self.node.log.warning("cannot save the progress", file=str(path), error=str(err))
            return
        self._save_error = ""
        self._saved, self._saved_wall_s = snap, now

    def _alive(self, name: str, up: bool) -> None:
        self._events.put(lambda: self.brain.on_service(name, up))

    def _tick_every(self, period_s: float) -> None:
        """The core's own clock (alarms the timer lost, a resume waiting), on the mesh clock."""

        def tick() -> None:
            now = self.ports.now()
            self._events.put(lambda: self.brain.on_tick(now))
            if not self.node.stopping:
                self.node.clock.call_later(period_s, tick)

        self.node.clock.call_later(period_s, tick)

    def _command(self, msg: brain_pb2.Command) -> None:
        self.brain.on_command(command_from_proto(msg))

    def _pose(self, msg: localizer_pb2.LocalizedPose) -> None:
        self.frames.update(msg)
        p = msg.pose
        self.brain.on_pose(p.x_m, p.y_m, p.yaw_rad, p.stamp_s or self.ports.now())
        mode = _MODE_NAMES.get(msg.mode)
        if mode is not None:
            self.brain.on_localization(mode, "on localizer/pose")

    def _localizer_state(self, msg: localizer_pb2.LocalizerState) -> None:
        mode = _MODE_NAMES.get(msg.mode)
        if mode is None:
            self.node.log.warning("localizer/state without a mode: ignored", mode=msg.mode)
            return
        self.brain.on_localization(mode, msg.reason)

    def _obstacles(self, msg: base_pb2.SensedObstacles) -> None:
        """Sensed in the base's odometry frame: on the map with the localizer's transform."""
        placed = []
        for o in msg.obstacles:
            at = self.frames.point(o.center.x_m, o.center.y_m)
            if at is None:
                return  # no localizer/pose yet: nowhere to put them
            placed.append(Obstacle(at[0], at[1], o.radius_m))
        self.brain.on_obstacles(placed)

    def _status(self, msg: nav_pb2.LocalStatus) -> None:
        self.brain.on_local_status(
            msg.goal_id, _LOCAL_STATES.get(msg.state, ""), msg.detail, msg.global_replans
        )

    def _duration(self, msg: sound_pb2.SoundDuration) -> None:
        self.brain.on_sound_duration(msg.request_id, msg.duration_s, msg.error.reason)

    def _alarm(self, msg: timer_pb2.TimerAlarm) -> None:
        self.brain.on_alarm(msg.timer_id, msg.last)

    def _battery(self, msg: base_pb2.Battery) -> None:
        self.brain.on_battery(msg.fraction, msg.charging)

    def _bumpers(self, msg: base_pb2.Bumpers) -> None:
        self.brain.on_bumpers(list(msg.pressed))

    def _incident(self, msg: common_pb2.Incident) -> None:
        if msg.source != "brain":
            self.node.log.info("incident", source=msg.source, kind=msg.kind, detail=msg.detail)

    def run(self) -> None:
        # Nothing is handled before the mesh clock runs: an alarm or a resume timed on
        # a sim clock not yet followed (0) would be due at once when it comes.
        if not self.node.clock.wait_started(CLOCK_WAIT_S):
            self.node.log.warning(f"no mesh clock in {CLOCK_WAIT_S:.0f} s: starting on it anyway")
        self._worker.start()
        self.ports.republish_state_every(self.brain.cfg.cycle_s * 2)
        self._tick_every(self.brain.cfg.cycle_s)
        self.node.run(on_stop=self._stop)

    def _stop(self) -> None:
        self._events.put(None)
        self._worker.join(timeout=2.0)
