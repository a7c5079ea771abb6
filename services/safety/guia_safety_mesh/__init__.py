"""The monitor on the mesh: its state on `safety/monitor`, an incident at each stop.

The adapter half of the monitor (the bases, simulator and PIC bridge, own
the monitor itself and feed it): converts a `Decision` to
`base.v1.SafetyMonitorState` and publishes it on every change of what acts
(the cap at most every `CAP_PERIOD_S` while only it changes) and every
`state_period_s`; each time the robot comes to be held at 0 toward where it
was told to go, a `safety_stop` incident (WARNING) naming the zone and the
reading.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from guia.base.v1 import safety_pb2
from guia.common.v1 import common_pb2
from guia_mesh import EVENT, Node, keys
from guia_safety.monitor import Cap, Decision, MonitorParams
from guia_safety.zones import Action

CAP_PERIOD_S = 0.1
ACTIONS = {
    Action.NONE: safety_pb2.SAFETY_ACTION_NONE,
    Action.SLOW: safety_pb2.SAFETY_ACTION_SLOW,
    Action.APPROACH: safety_pb2.SAFETY_ACTION_APPROACH,
    Action.STOP: safety_pb2.SAFETY_ACTION_STOP,
    Action.BUMPER: safety_pb2.SAFETY_ACTION_BUMPER,
    Action.NO_SCAN: safety_pb2.SAFETY_ACTION_NO_SCAN,
}
# incident(kind, detail, severity, code)
IncidentFn = Callable[[str, str, int, int], None]


def _speed(value: float) -> float:
    return -1.0 if math.isinf(value) else value


def cap_to_proto(cap: Cap, out: safety_pb2.SafetyCap) -> None:
    out.action = ACTIONS[cap.action]
    out.zone = cap.zone
    out.reading_index = cap.reading
    out.range_m = 0.0 if math.isnan(cap.range_m) else cap.range_m
    out.speed_m_s = _speed(cap.speed_m_s)


def state_to_proto(
    decision: Decision | None, params: MonitorParams | None, stamp_s: float
) -> safety_pb2.SafetyMonitorState:
    msg = safety_pb2.SafetyMonitorState(enabled=params is not None, stamp_s=stamp_s)
    msg.action = safety_pb2.SAFETY_ACTION_NONE
    msg.reading_index = -1
    msg.cap_m_s = -1.0
    if params is not None:
        msg.robot_radius_m = params.robot_radius_m
        for zone in params.zones:
            z = msg.zones.add(
                name=zone.name,
                action=ACTIONS[zone.action],
                max_speed_m_s=zone.max_speed_m_s,
                approach_time_s=zone.approach_time_s,
            )
            for x, y in zone.polygon:
                z.polygon.add(x_m=x, y_m=y)
    if decision is None:
        return msg
    acting = decision.acting
    if decision.holding:
        msg.action = ACTIONS[acting.action]
        msg.zone = acting.zone
        msg.reading_index = acting.reading
        msg.range_m = 0.0 if math.isnan(acting.range_m) else acting.range_m
    msg.cap_m_s = _speed(acting.speed_m_s)
    msg.holding = decision.holding
    msg.commanded_linear_m_s = decision.commanded_linear_m_s
    msg.allowed_linear_m_s = decision.linear_m_s
    cap_to_proto(decision.forward, msg.forward)
    cap_to_proto(decision.reverse, msg.reverse)
    return msg


class MonitorPublisher:
    def __init__(
        self,
        node: Node,
        params: MonitorParams | None,
        *,
        incident: IncidentFn,
        code: int,
        state_period_s: float = 1.0,
    ) -> None:
        self.params = params
        self._incident = incident
        self.code = code
        self.state_period_s = state_period_s
        self.pub = node.publisher(keys.SAFETY_MONITOR, safety_pb2.SafetyMonitorState, EVENT)
        self._key: tuple | None = None
        self._cap: float | None = None
        self._last_s = -math.inf
        self._stopped = False
        self.stops = 0
        self.last: Decision | None = None

    def update(self, decision: Decision | None, stamp_s: float, *, force: bool = False) -> None:
        """After each decision: publish what changed, report a new stop."""
        self.last = decision
        key: tuple = ()
        cap = None
        if decision is not None:
            a = decision.acting
            key = (decision.holding, a.action, a.zone, a.reading) if decision.holding else (False,)
            cap = round(a.speed_m_s, 2) if decision.holding else None
            stopped = decision.stopped
            if stopped and not self._stopped:
                self.stops += 1
                detail = (
                    f"the collision monitor holds the robot: {a.action.name.lower()}"
                    + (f" zone '{a.zone}'" if a.zone else "")
                    + (f", sensor {a.reading} at {a.range_m:.2f} m" if a.reading >= 0 else "")
                    + f" (commanded {decision.commanded_linear_m_s:.2f} m/s)"
                )
                self._incident("safety_stop", detail, common_pb2.SEVERITY_WARNING, self.code)
            self._stopped = stopped
        due = stamp_s - self._last_s >= self.state_period_s
        changed = key != self._key
        cap_moved = cap != self._cap and stamp_s - self._last_s >= CAP_PERIOD_S
        if force or due or changed or cap_moved or stamp_s < self._last_s:
            self._key, self._cap, self._last_s = key, cap, stamp_s
            self.pub.put(state_to_proto(decision, self.params, stamp_s))
