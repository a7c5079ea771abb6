"""The scenario runner's eyes and hands on the mesh: it collects the brain's
state, the simulator's ground truth, incidents and planner counters, and
sends the console's commands."""

from __future__ import annotations

import math
import threading
import time

from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2
from guia.sim.v1 import sim_pb2
from guia.sound.v1 import sound_pb2
from guia_mesh import EVENT, STREAM, MeshError, MeshOptions, Node, keys

from .narrate import Narrator
from .report import GoalResult, Observed


def _t(v: float) -> float | None:
    return v if v else None


# The pose traces the report compares keep one pose per this much sim time.
_TRACE_PERIOD_S = 0.1


def _mode_name(mode: int) -> str:
    """localizer.v1.LocalizerMode -> "tracking", "lost", ... ("unspecified")."""
    try:
        return localizer_pb2.LocalizerMode.Name(mode).removeprefix("LOCALIZER_MODE_").lower()
    except ValueError:
        return f"unknown ({mode})"


class Observer:
    def __init__(self, options: MeshOptions, narrator: Narrator | None = None) -> None:
        self.node = Node("scenario", options)
        self.narrator = narrator
        self.lock = threading.Condition()
        self.state: brain_pb2.BrainState | None = None
        self.acks: dict[int, brain_pb2.CommandAck] = {}
        self.stats: sim_pb2.SimStats | None = None
        self.true_poses: list[tuple[float, float, float]] = []
        self.true_yaw = 0.0  # of the latest true pose
        # Stamp of the last localizer/pose seen (the brain needs one to start a guide).
        self.pose_s: float | None = None
        self.pose_wall: float | None = None  # when it came (monotonic s)
        self.observed = Observed()
        # The incidents of severity error (someone has to see to them), as (t, kind, detail).
        self.errors: list[tuple[float, str, str]] = []
        self._last_safety: float | None = None
        # Charges the simulator counted before the guide started (a robot starting
        # on the charger counts one).
        self._charges_before = 0
        self._seq = 0
        self._cmd = self.node.publisher(keys.BRAIN_COMMAND, brain_pb2.Command, EVENT)
        self.node.asks(keys.SIM_CONTROL, sim_pb2.SimControl, sim_pb2.SimControlReply)  # a kidnap
        self.node.asks(keys.MAP_OBSTACLES, map_pb2.ObstaclesRequest, map_pb2.ObstaclesReply)
        sub = self.node.subscribe
        sub(keys.BRAIN_STATE, brain_pb2.BrainState, self._on_state, qos=EVENT)
        sub(keys.BRAIN_COMMAND_ACK, brain_pb2.CommandAck, self._on_ack, qos=EVENT)
        sub(keys.SIM_STATS, sim_pb2.SimStats, self._on_stats, qos=STREAM)
        sub(keys.SIM_TRUE_POSE, common_pb2.Pose2D, self._on_true_pose, qos=EVENT)
        sub(keys.LOCALIZER_POSE, localizer_pb2.LocalizedPose, self._on_pose, qos=STREAM)
        sub(keys.LOCALIZER_STATE, localizer_pb2.LocalizerState, self._on_localizer, qos=EVENT)
        sub(keys.INCIDENTS, common_pb2.Incident, self._on_incident, qos=EVENT)
        sub(keys.LOCAL_PLANNER_STATUS, nav_pb2.LocalStatus, self._on_local, qos=EVENT)
        sub(keys.MAP_SAFETY_STATE, map_pb2.SafetyState, self._on_safety, qos=EVENT)
        if narrator is not None:
            sub(keys.SOUND_STARTED, sound_pb2.SoundStarted, self._on_sound, qos=EVENT)

    # -- callbacks (Zenoh threads) --------------------------------------------------
    def _on_state(self, msg: brain_pb2.BrainState) -> None:
        with self.lock:
            self.state = msg
            self.lock.notify_all()
        if self.narrator is not None:
            self.narrator.brain_state(
                goal_id=msg.current_goal_id,
                goal_index=msg.goal_index,
                goal_count=msg.goal_count,
                goals=[(g.id, g.status, g.arrived_s) for g in msg.goals],
                t_s=msg.stamp_s,
            )

    def _on_sound(self, msg: sound_pb2.SoundStarted) -> None:
        if self.narrator is not None:
            self.narrator.sound_started(msg.sound_id, msg.duration_s, msg.stamp_s)

    def _on_ack(self, msg: brain_pb2.CommandAck) -> None:
        with self.lock:
            if msg.console_id == "scenario":
                self.acks[msg.seq] = msg
                self.lock.notify_all()

    def _on_stats(self, msg: sim_pb2.SimStats) -> None:
        with self.lock:
            self.stats = msg
            self.lock.notify_all()

    def _on_true_pose(self, msg: common_pb2.Pose2D) -> None:
        with self.lock:
            self.true_poses.append((msg.stamp_s, msg.x_m, msg.y_m))
            self.true_yaw = msg.yaw_rad
            if len(self.true_poses) > 20_000:
                del self.true_poses[:10_000]
            truths = self.observed.truths
            if not truths or msg.stamp_s >= truths[-1][0] + _TRACE_PERIOD_S:
                truths.append((msg.stamp_s, msg.x_m, msg.y_m))
            self.lock.notify_all()

    def _on_pose(self, msg: localizer_pb2.LocalizedPose) -> None:
        mode = _mode_name(msg.mode)
        with self.lock:
            self.pose_s = msg.stamp_s
            self.pose_wall = time.monotonic()
            estimates = self.observed.estimates
            if not estimates or msg.stamp_s >= estimates[-1][0] + _TRACE_PERIOD_S:
                estimates.append((msg.stamp_s, msg.pose.x_m, msg.pose.y_m, mode))
            self.lock.notify_all()

    def _on_localizer(self, msg: localizer_pb2.LocalizerState) -> None:
        if msg.mode == localizer_pb2.LOCALIZER_MODE_UNSPECIFIED:
            return  # not started yet (no odometry): no mode to change from or to
        mode = _mode_name(msg.mode)
        with self.lock:
            changes = self.observed.localizer
            if not changes or changes[-1][1] != mode:
                changes.append((msg.stamp_s, mode, msg.reason))
        if self.narrator is not None and (not changes or changes[-1][0] == msg.stamp_s):
            self.narrator.incident("localizer", f"{mode}: {msg.reason}", msg.stamp_s)

    def _on_incident(self, msg: common_pb2.Incident) -> None:
        with self.lock:
            self.observed.incidents.append((msg.stamp_s, msg.kind, f"{msg.source}: {msg.detail}"))
            if msg.severity == common_pb2.SEVERITY_ERROR:
                self.errors.append((msg.stamp_s, msg.kind, f"{msg.source}: {msg.detail}"))
        if self.narrator is not None:
            self.narrator.incident(msg.kind, f"{msg.source}: {msg.detail}", msg.stamp_s)

    def _on_local(self, msg: nav_pb2.LocalStatus) -> None:
        if self.narrator is not None:
            state = nav_pb2.LocalState.Name(msg.state).removeprefix("LOCAL_STATE_").lower()
            self.narrator.local_status(state, msg.detail, msg.stamp_s)
        with self.lock:
            old = self.observed.local_counters.get(msg.goal_id, (0, 0, 0))
            new = (msg.local_replans, msg.global_replans, msg.safety_reductions)
            self.observed.local_counters[msg.goal_id] = tuple(  # type: ignore[assignment]
                max(a, b) for a, b in zip(old, new, strict=True)
            )

    def _on_safety(self, msg: map_pb2.SafetyState) -> None:
        with self.lock:
            if self._last_safety is not None and msg.global_safety_m < self._last_safety - 1e-9:
                self.observed.map_safety_reductions += 1
            self._last_safety = msg.global_safety_m

    # -- commands ------------------------------------------------------------------
    def command(self, timeout_s: float = 5.0, **fields: object) -> brain_pb2.CommandAck:
        """Send a console command and wait (wall time) for its ack."""
        with self.lock:
            self._seq += 1
            seq = self._seq
        msg = brain_pb2.Command(console_id="scenario", seq=seq, **fields)  # type: ignore[arg-type]
        deadline = time.monotonic() + timeout_s
        next_send = 0.0
        with self.lock:
            while seq not in self.acks:
                now = time.monotonic()
                if now > deadline:
                    raise TimeoutError(f"no ack from the brain for {msg.WhichOneof('command')}")
                if now >= next_send:  # the brain may not have matched us yet: resend
                    self.lock.release()
                    try:
                        self._cmd.put(msg)
                    finally:
                        self.lock.acquire()
                    next_send = now + 1.0
                self.lock.wait(0.1)
            return self.acks[seq]

    def start_guide(self) -> brain_pb2.CommandAck:
        with self.lock:
            self._charges_before = self.stats.charges if self.stats is not None else 0
        return self.command(start_guide=brain_pb2.StartGuide())

    def take_over(self) -> brain_pb2.CommandAck:
        return self.command(set_mode=brain_pb2.SetMode(mode=brain_pb2.MODE_USER))

    def teleop(self, move: int) -> brain_pb2.CommandAck:
        return self.command(teleop=base_pb2.TeleopCommand(move=move))

    def teleport(self, x_m: float, y_m: float, yaw_rad: float) -> str:
        """Carry the robot (its true pose) there: "" when done, else why not."""
        req = sim_pb2.SimControl(action=sim_pb2.SIM_ACTION_TELEPORT)
        req.pose.x_m, req.pose.y_m, req.pose.yaw_rad = x_m, y_m, yaw_rad
        try:
            reply = self.node.query(keys.SIM_CONTROL, req, sim_pb2.SimControlReply, timeout_s=3.0)
        except MeshError as err:
            return str(err)
        return reply.error.reason if reply.error.code else ""

    def true_pose(self) -> tuple[float, float, float] | None:
        """The latest (t, x, y) of the simulator's true pose."""
        with self.lock:
            return self.true_poses[-1] if self.true_poses else None

    # -- queries ---------------------------------------------------------------
    def alive(self) -> set[str]:
        prefix = self.node.key(keys.ALIVE) + "/"
        names = set()
        for reply in self.node.session.liveliness().get(
            self.node.key(f"{keys.ALIVE}/*"), timeout=1.0
        ):
            if reply.ok is not None:
                names.add(str(reply.ok.key_expr).removeprefix(prefix))
        return names

    def wait_stats_after(self, t_s: float, timeout_s: float) -> bool:
        """Wait (wall time) for a sim/stats stamped at or after `t_s` (sim seconds)."""
        with self.lock:
            return self.lock.wait_for(
                lambda: self.stats is not None and self.stats.stamp_s >= t_s, timeout=timeout_s
            )

    def speed_at(self, t0: float) -> list[tuple[float, float, float]]:
        """(start, end, mean true speed) of each interval between true poses after `t0` (sim s)."""
        with self.lock:
            poses = [p for p in self.true_poses if p[0] >= t0 - 0.5]
        out = []
        for (ta, xa, ya), (tb, xb, yb) in zip(poses, poses[1:], strict=False):
            if tb > ta:
                out.append((ta, tb, math.hypot(xb - xa, yb - ya) / (tb - ta)))
        return out

    def snapshot(self) -> Observed:
        """What was seen so far, as the report's input."""
        with self.lock:
            o = self.observed
            s = self.state
            if s is not None:
                o.completed = s.tour_finished and s.tour_completed
                o.goals = [
                    GoalResult(
                        g.id,
                        g.status,
                        _t(g.arrived_s),
                        _t(g.action_started_s),
                        g.action_s if g.action_started_s else None,
                        _t(g.left_s),
                    )
                    for g in s.goals
                ]
            if self.stats is not None:
                o.collisions = self.stats.collisions
                o.min_clearance_m = self.stats.min_clearance_m
                o.distance_m = self.stats.distance_m
                o.charges = max(0, self.stats.charges - self._charges_before)
            return o

    def close(self) -> None:
        self.node.close()
