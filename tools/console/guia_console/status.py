"""What the console knows of the robot, updated from messages. No mesh here.

Every console builds this from the same published keys, so two consoles
show the same live state. `to_dict()` is the `status --json` output.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from guia.base.v1 import base_pb2, safety_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.nav.v1 import nav_pb2
from guia.sound.v1 import sound_pb2

_SEVERITY = {
    common_pb2.SEVERITY_INFO: "info",
    common_pb2.SEVERITY_WARNING: "warning",
    common_pb2.SEVERITY_ERROR: "error",
}


def _enum_word(enum: Any, value: int, prefix: str) -> str:
    try:
        return str(enum.Name(value)).removeprefix(prefix).lower()
    except ValueError:
        return f"unknown({value})"


def _mode_word(mode: int) -> str:
    """A localizer mode as a word: `tracking`, `lost`, ... (`unspecified` before one)."""
    return _enum_word(localizer_pb2.LocalizerMode, mode, "LOCALIZER_MODE_")


@dataclass
class RobotStatus:
    """Latest pose, localizer, brain state, battery, sound, local planner and incidents;
    thread-safe."""

    max_incidents: int = 50
    pose: dict[str, Any] | None = None
    localizer: dict[str, Any] | None = None
    brain: dict[str, Any] | None = None
    battery: dict[str, Any] | None = None
    sound: str | None = None
    local: dict[str, Any] | None = None
    #: The base's collision monitor (`safety/monitor`).
    safety: dict[str, Any] | None = None
    alive: list[str] = field(default_factory=list)
    incidents: deque[dict[str, Any]] = field(init=False)
    #: Wall time (monotonic) of the last message of any kind; None before the first.
    last_message_s: float | None = None
    #: Incidents received in all (the deque keeps the last `max_incidents`).
    incidents_seen: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    def __post_init__(self) -> None:
        self.incidents = deque(maxlen=self.max_incidents)

    def _touch(self, now_s: float) -> None:
        self.last_message_s = now_s

    def on_localized_pose(self, msg: localizer_pb2.LocalizedPose, now_s: float) -> None:
        """The robot's map pose as the localizer has it (`localizer/pose`)."""
        pose = msg.pose
        cov = list(msg.covariance)
        with self._lock:
            self.pose = {
                "x_m": pose.x_m,
                "y_m": pose.y_m,
                "yaw_rad": pose.yaw_rad,
                "yaw_deg": math.degrees(pose.yaw_rad),
                "stamp_s": msg.stamp_s or pose.stamp_s,
                "mode": _mode_word(msg.mode),
                # 1σ of the position (m) and heading (degrees), when the covariance says.
                "std_xy_m": math.sqrt(max(cov[0] + cov[4], 0.0)) if len(cov) == 9 else None,
                "std_yaw_deg": math.degrees(math.sqrt(max(cov[8], 0.0))) if len(cov) == 9 else None,
            }
            self._touch(now_s)

    def on_localizer_state(self, msg: localizer_pb2.LocalizerState, now_s: float) -> None:
        with self._lock:
            self.localizer = {
                "mode": _mode_word(msg.mode),
                "reason": msg.reason,
                "match": msg.match,
                "particles": msg.particles,
                "used_beams": msg.used_beams,
                "skipped_beams": msg.skipped_beams,
                "beacons": msg.beacons,
                "stamp_s": msg.stamp_s,
            }
            self._touch(now_s)

    def on_brain_state(self, msg: brain_pb2.BrainState, now_s: float) -> None:
        with self._lock:
            self.brain = {
                "state": msg.state,
                "mode": _enum_word(brain_pb2.Mode, msg.mode, "MODE_"),
                "tour_id": msg.tour_id,
                "current_goal_id": msg.current_goal_id,
                "goal_index": msg.goal_index,
                "goal_count": msg.goal_count,
                "detail": msg.detail,
                "localization": _mode_word(msg.localization),
                "stamp_s": msg.stamp_s,
            }
            self._touch(now_s)

    def on_battery(self, msg: base_pb2.Battery, now_s: float) -> None:
        with self._lock:
            self.battery = {
                "fraction": msg.fraction,
                "voltage_v": msg.voltage_v,
                "charging": msg.charging,
            }
            self._touch(now_s)

    def on_incident(self, msg: common_pb2.Incident, now_s: float) -> None:
        with self._lock:
            item: dict[str, Any] = {
                "kind": msg.kind,
                "detail": msg.detail,
                "source": msg.source,
                "severity": _SEVERITY.get(msg.severity, "unspecified"),
                "stamp_s": msg.stamp_s,
            }
            if msg.HasField("where"):
                item["where"] = [msg.where.x_m, msg.where.y_m]
            self.incidents.append(item)
            self.incidents_seen += 1
            self._touch(now_s)

    def on_sound_started(self, msg: sound_pb2.SoundStarted, now_s: float) -> None:
        with self._lock:
            self.sound = msg.sound_id
            self._touch(now_s)

    def on_sound_finished(self, msg: sound_pb2.SoundFinished, now_s: float) -> None:
        with self._lock:
            if self.sound == msg.sound_id:
                self.sound = None
            self._touch(now_s)

    def on_safety(self, msg: safety_pb2.SafetyMonitorState, now_s: float) -> None:
        with self._lock:
            self.safety = {
                "enabled": msg.enabled,
                "holding": msg.holding,
                "action": _enum_word(safety_pb2.SafetyAction, msg.action, "SAFETY_ACTION_"),
                "zone": msg.zone,
                "reading_index": msg.reading_index,
                "range_m": msg.range_m,
                "cap_m_s": msg.cap_m_s,
            }
            self._touch(now_s)

    def on_local_status(self, msg: nav_pb2.LocalStatus, now_s: float) -> None:
        with self._lock:
            self.local = {
                "state": _enum_word(nav_pb2.LocalState, msg.state, "LOCAL_STATE_"),
                "goal_id": msg.goal_id,
                "detail": msg.detail,
                "deviation_m": msg.deviation_m,
            }
            self._touch(now_s)

    def set_alive(self, names: list[str]) -> None:
        with self._lock:
            self.alive = sorted(names)

    def to_dict(self, now_s: float | None = None) -> dict[str, Any]:
        """A JSON-ready snapshot. `age_s`: seconds since the last message (None: never)."""
        with self._lock:
            age = None
            if now_s is not None and self.last_message_s is not None:
                age = round(now_s - self.last_message_s, 3)
            return {
                "pose": dict(self.pose) if self.pose else None,
                "localizer": dict(self.localizer) if self.localizer else None,
                "brain": dict(self.brain) if self.brain else None,
                "battery": dict(self.battery) if self.battery else None,
                "sound": self.sound,
                "local_planner": dict(self.local) if self.local else None,
                "safety": dict(self.safety) if self.safety else None,
                "incidents": list(self.incidents),
                "incidents_seen": self.incidents_seen,
                "alive": list(self.alive),
                "age_s": age,
            }


def format_lines(snapshot: dict[str, Any]) -> dict[str, str]:
    """Short display lines for the TUI and `status` (without --json), by field."""
    pose = snapshot.get("pose")
    brain = snapshot.get("brain")
    battery = snapshot.get("battery")
    local = snapshot.get("local_planner")
    localizer = snapshot.get("localizer")
    lines = {
        "pose": _pose_line(pose) if pose else "no pose yet",
        "localizer": _localizer_line(localizer) if localizer else "no localizer state yet",
        "state": (
            f"{brain['state'] or '?'} ({brain['mode']})"
            + (f" · {brain['detail']}" if brain["detail"] else "")
            if brain
            else "no brain state yet"
        ),
        "goal": (
            f"{brain['current_goal_id']} ({brain['goal_index'] + 1}/{brain['goal_count']})"
            + (f" · tour {brain['tour_id']}" if brain["tour_id"] else "")
            if brain and brain["current_goal_id"]
            else "none"
        ),
        "battery": (
            f"{100 * battery['fraction']:.0f} %  {battery['voltage_v']:.1f} V"
            + ("  charging" if battery["charging"] else "")
            if battery
            else "unknown"
        ),
        "sound": snapshot.get("sound") or "silent",
        "local": f"{local['state']}" + (f" · {local['detail']}" if local["detail"] else "")
        if local
        else "unknown",
        "alive": ", ".join(snapshot.get("alive") or []) or "nobody",
        "safety": _safety_line(snapshot.get("safety")),
    }
    return lines


def _safety_line(safety: dict[str, Any] | None) -> str:
    """`HOLDING: stop zone 'stop', sensor 0 at 0.09 m (cap 0.00 m/s)`, or `clear`."""
    if safety is None:
        return "unknown"
    if not safety["enabled"]:
        return "off"
    if not safety["holding"]:
        return "clear"
    line = f"HOLDING: {safety['action']}"
    if safety["zone"]:
        line += f" zone '{safety['zone']}'"
    if safety["reading_index"] >= 0:
        line += f", sensor {safety['reading_index']} at {safety['range_m']:.2f} m"
    return line + f" (cap {max(0.0, safety['cap_m_s']):.2f} m/s)"


def _pose_line(pose: dict[str, Any]) -> str:
    line = f"x {pose['x_m']:.2f} m  y {pose['y_m']:.2f} m  heading {pose['yaw_deg']:.0f}°"
    if pose.get("std_xy_m") is not None:
        line += f"  ±{100 * pose['std_xy_m']:.0f} cm ±{pose['std_yaw_deg']:.0f}°"
    return line


def _localizer_line(localizer: dict[str, Any]) -> str:
    """`tracking · match 0.82 · 300 particles · 2 beacons · converged`."""
    parts = [localizer["mode"], f"match {localizer['match']:.2f}"]
    parts.append(f"{localizer['particles']} particles")
    if localizer["beacons"]:
        parts.append(f"{localizer['beacons']} beacons")
    if localizer["reason"]:
        parts.append(localizer["reason"])
    return " · ".join(parts)
