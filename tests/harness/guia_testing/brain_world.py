"""The brain's world, played by a test's probe: the map's tour, the global
planner's plans and the map's safety state (queryables), console commands, and
liveliness tokens of the services a test stands in for."""

from __future__ import annotations

import threading
from typing import Any

from guia.brain.v1 import brain_pb2
from guia.map.v1 import map_pb2
from guia.nav.v1 import nav_pb2

from .probe import Probe


class FakeNav:
    """map/tour + global_planner/plan + map/safety queryables on the probe."""

    def __init__(self, probe: Probe, goals: list[tuple], *, blocked_goal: Any = None) -> None:
        self.plans: list[nav_pb2.PlanRequest] = []
        self.tour_requests: list[map_pb2.TourRequest] = []
        self.safety: list[map_pb2.SafetyRequest] = []
        self.goals = goals
        self.blocked_goal = blocked_goal
        self.lock = threading.Lock()
        probe.queryable("map/tour", map_pb2.TourRequest, map_pb2.TourReply, self.tour)
        probe.queryable("global_planner/plan", nav_pb2.PlanRequest, nav_pb2.PlanResult, self.plan)
        probe.queryable("map/safety", map_pb2.SafetyRequest, map_pb2.SafetyState, self.safe)

    def tour(self, req: map_pb2.TourRequest) -> map_pb2.TourReply:
        self.tour_requests.append(req)
        reply = map_pb2.TourReply()
        reply.tour.id = "t1"
        for gid, x, y, sound, action, leave in self.goals:
            g = reply.tour.goals.add(id=gid, sound_id=sound, kind="vitrina")
            g.position.x_m, g.position.y_m = x, y
            g.action_time_s, g.leave_time_s = action, leave
        return reply

    def plan(self, req: nav_pb2.PlanRequest) -> nav_pb2.PlanResult:
        with self.lock:
            self.plans.append(req)
        res = nav_pb2.PlanResult(request_id=req.request_id)
        if self.blocked_goal and (req.goal.x_m, req.goal.y_m) == self.blocked_goal:
            res.status = nav_pb2.PLAN_STATUS_NO_PATH
            res.error.code, res.error.reason = 201, "no path"
            return res
        res.status = nav_pb2.PLAN_STATUS_OK
        res.path.waypoints.add().CopyFrom(req.start)
        res.path.waypoints.add().CopyFrom(req.goal)
        return res

    def safe(self, req: map_pb2.SafetyRequest) -> map_pb2.SafetyState:
        self.safety.append(req)
        return map_pb2.SafetyState(global_safety_m=0.3, clamped=False)


def command(probe: Probe, seq: int, **kw: Any) -> None:
    probe.publish("brain/command", brain_pb2.Command(console_id="test", seq=seq, **kw))


def token(probe: Probe, name: str) -> Any:
    """A liveliness token `alive/<name>` on the probe's session: the service, as far
    as anyone watching can tell (`undeclare()` it to make it go)."""
    return probe.node.session.liveliness().declare_token(probe.node.key(f"alive/{name}"))
