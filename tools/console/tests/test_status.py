"""The status snapshot (the `status --json` output) and its display lines."""

import json
import math

from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia.sound.v1 import sound_pb2
from guia_console.status import RobotStatus, format_lines


def test_empty_status_says_so():
    snap = RobotStatus().to_dict(10.0)
    assert snap["age_s"] is None and snap["pose"] is None
    lines = format_lines(snap)
    assert lines["pose"] == "no pose yet"
    assert lines["state"] == "no brain state yet"


def test_messages_fill_the_snapshot():
    s = RobotStatus(max_incidents=2)
    s.on_localized_pose(
        localizer_pb2.LocalizedPose(
            pose=common_pb2.Pose2D(x_m=1.0, y_m=2.0, yaw_rad=math.pi / 2, frame="map"),
            odom=common_pb2.Pose2D(x_m=0.5, y_m=2.0, frame="odom"),
            mode=localizer_pb2.LOCALIZER_MODE_TRACKING,
        ),
        1.0,
    )
    state = brain_pb2.BrainState(
        state="guide", mode=brain_pb2.MODE_AUTOMATIC, tour_id="t", current_goal_id="Vitrina1",
        goal_index=1, goal_count=3,
    )  # fmt: skip
    s.on_brain_state(state, 1.0)
    s.on_battery(base_pb2.Battery(fraction=0.8, voltage_v=12.1, charging=True), 1.0)
    s.on_sound_started(sound_pb2.SoundStarted(sound_id="v1"), 1.0)
    for i in range(3):
        s.on_incident(common_pb2.Incident(kind=f"k{i}", severity=common_pb2.SEVERITY_ERROR), 2.0)
    snap = s.to_dict(2.5)
    json.dumps(snap)  # JSON-ready
    assert snap["age_s"] == 0.5
    assert snap["brain"]["mode"] == "automatic"
    assert [i["kind"] for i in snap["incidents"]] == ["k1", "k2"]
    assert snap["incidents_seen"] == 3
    lines = format_lines(snap)
    assert lines["pose"] == "x 1.00 m  y 2.00 m  heading 90°"  # no covariance: no spread
    assert snap["pose"]["mode"] == "tracking"
    assert lines["goal"] == "Vitrina1 (2/3) · tour t"
    assert lines["battery"] == "80 %  12.1 V  charging"
    assert lines["sound"] == "v1"
    s.on_sound_finished(sound_pb2.SoundFinished(sound_id="v1"), 3.0)
    assert s.to_dict()["sound"] is None


def test_unknown_enum_value_does_not_crash():
    s = RobotStatus()
    s.on_brain_state(brain_pb2.BrainState(state="x", mode=7), 0.0)  # type: ignore[arg-type]
    assert s.to_dict()["brain"]["mode"] == "unknown(7)"


def test_localizer_state_and_the_pose_spread_are_shown():
    s = RobotStatus()
    assert format_lines(s.to_dict())["localizer"] == "no localizer state yet"
    s.on_localized_pose(
        localizer_pb2.LocalizedPose(
            pose=common_pb2.Pose2D(x_m=3.0, y_m=4.0, yaw_rad=0.0),
            covariance=[0.0016, 0, 0, 0, 0.0009, 0, 0, 0, math.radians(2.0) ** 2],
            mode=localizer_pb2.LOCALIZER_MODE_RELOCALIZING,
        ),
        1.0,
    )
    s.on_localizer_state(
        localizer_pb2.LocalizerState(
            mode=localizer_pb2.LOCALIZER_MODE_LOST, reason="readings do not match the map",
            particles=500, match=0.214, used_beams=9, skipped_beams=7, beacons=2,
        ),
        2.0,
    )  # fmt: skip
    s.on_brain_state(
        brain_pb2.BrainState(state="lost", localization=localizer_pb2.LOCALIZER_MODE_LOST), 2.0
    )
    snap = s.to_dict(2.0)
    json.dumps(snap)
    assert snap["localizer"]["skipped_beams"] == 7 and snap["brain"]["localization"] == "lost"
    lines = format_lines(snap)
    assert lines["pose"] == "x 3.00 m  y 4.00 m  heading 0°  ±5 cm ±2°"
    assert lines["localizer"] == (
        "lost · match 0.21 · 500 particles · 2 beacons · readings do not match the map"
    )


def test_the_collision_monitor_holding_the_robot_is_shown():
    from guia.base.v1 import safety_pb2

    status = RobotStatus()
    assert format_lines(status.to_dict())["safety"] == "unknown"
    msg = safety_pb2.SafetyMonitorState(
        enabled=True, action=safety_pb2.SAFETY_ACTION_NONE, reading_index=-1, cap_m_s=-1.0
    )
    status.on_safety(msg, 1.0)
    assert format_lines(status.to_dict())["safety"] == "clear"
    msg.holding, msg.action, msg.zone = True, safety_pb2.SAFETY_ACTION_STOP, "stop"
    msg.reading_index, msg.range_m, msg.cap_m_s = 0, 0.09, 0.0
    status.on_safety(msg, 2.0)
    line = format_lines(status.to_dict())["safety"]
    assert line == "HOLDING: stop zone 'stop', sensor 0 at 0.09 m (cap 0.00 m/s)"
    assert json.dumps(status.to_dict())
