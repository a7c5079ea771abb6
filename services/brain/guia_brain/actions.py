"""The brain's guide, navigation, blocked and charging actions (seed §2.3.3.3-4).

A mixin of `core.Brain`: the `_a_<name>` methods are actions the machine
file names; the `alarm_<name>` methods handle the brain's timer alarms;
`on_local_status` and `on_sound_*` turn replies into transitions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .codes import ERR_BLOCKED, ERR_TOUR, ERR_UNREACHABLE
from .ports import (
    PLAN_GOAL_BLOCKED,
    PLAN_MAP_UNAVAILABLE,
    PLAN_NO_PATH,
    PLAN_OK,
    PLAN_START_BLOCKED,
    PlanOutcome,
    PortError,
)
from .timing import GoalTiming, eta_s
from .tour import ACTIVE, REACHED, UNREACHABLE, TourGoal, TourRun

if TYPE_CHECKING:
    from .config import BrainConfig
    from .ports import Ports

_RETRY_WITH_LESS_SAFETY = (PLAN_NO_PATH, PLAN_START_BLOCKED, PLAN_GOAL_BLOCKED)
# A tour started before the base's first pose waits this long for it (mesh s).
FIRST_POSE_WAIT_S = 5.0


@dataclass
class PendingAlarm:
    """An alarm asked of the timer service, as the brain accounts for it."""

    due_s: float  # the next firing, mesh time
    period_s: float
    count: int  # firings left; 0: forever
    noted_late: bool = False  # logged once as overdue


class NavigationActions:
    cfg: BrainConfig
    ports: Ports
    pose: tuple[float, float, float] | None
    speed_m_s: float
    detail: str
    _pending_command: object

    def fire(self, transition: str, detail: str | None = None) -> bool:
        raise NotImplementedError

    def publish(self) -> None:
        raise NotImplementedError

    def remaining_m(self) -> float:
        raise NotImplementedError

    def lost_before_leg(self) -> bool:
        raise NotImplementedError

    # --- state --------------------------------------------------------------

    def init_navigation(self) -> None:
        self.run: TourRun | None = None
        self.timing: GoalTiming | None = None
        self.leg_goal_id = 0
        self.leg_goal: tuple[float, float] | None = None
        self.leg_waypoints: list[tuple[float, float]] = []
        # The leg's plan as sent (None: free navigation), for sending it again.
        self.leg_plan: PlanOutcome | None = None
        self.leg_arrived = False
        self.leave_scheduled = False
        self.awaiting_pose = False
        self.generation = 0
        self.sound_request = 0
        self.goal_sound_request = 0
        self.safety_reduced = 0
        self.safety_reductions = 0
        self.blocked_attempts = 0
        self.charge_attempts = 0
        self.at_charger = False
        self.charges = 0
        self._pose_stamp: float | None = None
        self._progress: tuple[float, float, float] | None = None  # x, y, t
        # The least remaining path length of the leg so far, and when it last fell by
        # progress_min_m (the progress check: moving is not getting anywhere).
        self._best_remaining: tuple[float, float] | None = None  # m, t
        self._leg_global_replans = 0
        # Pending alarms by timer id: when each is due (mesh s), its period and how many
        # firings are left (0: forever). The brain keeps its own account so that an
        # alarm the timer service lost (it restarted) is re-armed or handled here.
        self._alarms: dict[str, PendingAlarm] = {}
        self._timing_index = -1
        self._stopped_detail = ""
        self._no_charge_reported = False

    # --- alarms (the timer service, reply on brain/alarm) ---------------------

    def bump_generation(self) -> None:
        """Forget every pending alarm: they belong to what the brain was doing."""
        for timer_id in self._alarms:
            self.ports.cancel_alarm(timer_id)
        self._alarms.clear()
        self.generation += 1

    def alarm(self, name: str, period_s: float, count: int) -> None:
        timer_id = f"{name}#{self.generation}"
        period_s = max(period_s, 1e-3)
        self._alarms[timer_id] = PendingAlarm(self.ports.now() + period_s, period_s, count)
        self.ports.set_alarm(timer_id, period_s, count)

    def cancel(self, name: str) -> None:
        timer_id = f"{name}#{self.generation}"
        if self._alarms.pop(timer_id, None) is not None:
            self.ports.cancel_alarm(timer_id)

    def on_alarm(self, timer_id: str, last: bool) -> None:
        name, _, gen = timer_id.partition("#")
        pending = self._alarms.get(timer_id)
        if gen != str(self.generation) or pending is None:
            return  # stale: from something the brain stopped doing
        if last or pending.count == 1:
            del self._alarms[timer_id]
        else:
            pending.due_s += pending.period_s
            pending.count = max(0, pending.count - 1) if pending.count else 0
        handler = getattr(self, "alarm_" + name, None)
        if handler is not None:
            handler()

    def next_sound_request(self) -> int:
        self.sound_request += 1
        return self.sound_request

    # --- leg bookkeeping ----------------------------------------------------

    def end_navigation(self) -> None:
        self.bump_generation()
        self.leg_goal_id += 1  # statuses of the old goal are ignored from now on
        self.leg_goal = None
        self.leg_waypoints = []
        self.leg_arrived = False
        self.leave_scheduled = False

    def _restore_safety(self) -> None:
        if self.safety_reduced:
            self.safety_reduced = 0
            try:
                self.ports.restore_safety()
            except PortError as err:
                self.detail = f"could not restore the safety distance: {err}"

    def _plan(self, goal: tuple[float, float]) -> PlanOutcome | None:
        """Plan from the pose to `goal`, reducing the safety distance when no
        path exists (seed chapter 6); None when no planner or map answers."""
        assert self.pose is not None
        start = self.pose[:2]
        try:
            try:
                outcome = self.ports.plan(start, goal)
            except PortError:
                outcome = self.ports.plan(start, goal)  # one more try: a busy planner
            while (
                outcome.status in _RETRY_WITH_LESS_SAFETY
                and self.safety_reduced < self.cfg.max_safety_reductions
            ):
                if not self.ports.reduce_safety(self.cfg.safety_reduce_percent):
                    break
                self.safety_reduced += 1
                self.safety_reductions += 1
                outcome = self.ports.plan(start, goal)
        except PortError as err:
            self.detail = f"no global planner: {err}"
            return None
        if outcome.status == PLAN_MAP_UNAVAILABLE:
            self.detail = f"map unavailable: {outcome.reason}"
            return None
        return outcome

    def _start_leg(self, goal: tuple[float, float], plan: PlanOutcome | None) -> None:
        self.bump_generation()
        self.leg_goal_id += 1
        self.leg_goal = goal
        self.leg_arrived = False
        self.leave_scheduled = False
        assert self.pose is not None
        self.leg_waypoints = list(plan.waypoints) if plan else [self.pose[:2], goal]
        self.leg_plan = plan
        self._progress = (self.pose[0], self.pose[1], self.ports.now())
        self._best_remaining = None
        self._leg_global_replans = 0
        self.ports.send_goal(self.leg_goal_id, goal, plan, self.cfg.goal_margin_m)
        self.alarm("watchdog", self.cfg.cycle_s, 0)

    def navigation_pose(self) -> None:
        if self.leg_goal is None or self.pose is None:
            return
        now = self.ports.now()
        x, y, _ = self.pose
        if self._progress is None or math.hypot(x - self._progress[0], y - self._progress[1]) > 0.1:
            self._progress = (x, y, now)
        t = self.timing
        if not self.leg_arrived and t is not None and t.starts_before_arrival:
            if t.due_before_arrival(eta_s(self.remaining_m(), self.speed_m_s)):
                self.fire("action_due")

    def alarm_watchdog(self) -> None:
        if self.leg_goal is None or self.leg_arrived or self._progress is None:
            return
        now = self.ports.now()
        still_s = now - self._progress[2]
        if still_s > self.cfg.stuck_timeout_s:
            self.fire("blocked", detail=f"not moving for {still_s:.1f} s")
            return
        self._check_progress(now)

    def _check_progress(self, now: float) -> None:
        """A robot that moves but gets nowhere (back and forth between two ways
        round an obstacle, circling) is blocked too: the leg's remaining path
        length must fall by `progress_min_m` within `progress_window_s`."""
        remaining = self.remaining_m()
        if not math.isfinite(remaining):
            return
        best = self._best_remaining
        if best is None or remaining <= best[0] - self.cfg.progress_min_m:
            self._best_remaining = (remaining, now)
            return
        if now - best[1] > self.cfg.progress_window_s:
            self._best_remaining = (remaining, now)  # one report per window
            self.fire(
                "blocked",
                detail=(
                    f"no progress: {remaining:.1f} m left, not {self.cfg.progress_min_m:.2f} m"
                    f" nearer than {best[0]:.1f} m in {now - best[1]:.0f} s"
                ),
            )

    def on_local_status(
        self, goal_id: int, state: str, detail: str, global_replans: int = 0
    ) -> None:
        if goal_id != self.leg_goal_id or self.leg_goal is None:
            return
        if global_replans > self._leg_global_replans:
            # The local planner follows a new global path the brain does not have:
            # the leg's remaining length is measured afresh from here.
            self._leg_global_replans = global_replans
            self._best_remaining = None
        if state == "arrived" and not self.leg_arrived:
            self.leg_arrived = True
            self.fire("arrived", detail=f"arrived at {self._goal_name()}")
        elif state == "blocked":
            self.fire("blocked", detail=detail or "local planner blocked")
        elif state == "stopped":
            # Something inside the robot zone: if it does not go away, escape from it.
            self._stopped_detail = detail or "local planner stopped"
            self.alarm("stopped", self.cfg.stopped_grace_s, 1)
        else:
            self.cancel("stopped")

    def alarm_stopped(self) -> None:
        if self.leg_goal is not None and not self.leg_arrived:
            self.fire(
                "blocked",
                detail=f"stopped for {self.cfg.stopped_grace_s:.0f} s: " + self._stopped_detail,
            )

    def _goal_name(self) -> str:
        if self.state_name() == "charging":
            return "the charging station"
        goal = self.run.current if self.run else None
        return goal.id if goal else "goal"

    def state_name(self) -> str:
        raise NotImplementedError

    # --- guide ----------------------------------------------------------------

    def _a_load_tour(self) -> None:
        cmd = self._pending_command
        path = getattr(cmd, "tour_path", "") if cmd is not None else ""
        try:
            tour = self.ports.fetch_tour(path)
        except PortError as err:
            self.run = TourRun("", [], failed=f"cannot load the tour: {err}")
            return
        goals = self.tour_goals(tour.goals)
        self.run = TourRun(
            tour.id, goals, failed="" if goals else "the tour has no goals", tour_path=path
        )

    def tour_goals(self, goals: list[TourGoal]) -> list[TourGoal]:
        """A tour's goals as the brain runs them: 0 action and leave times take the defaults."""
        return [
            TourGoal(
                g.id,
                g.x_m,
                g.y_m,
                g.sound_id,
                g.kind,
                g.action_time_s or self.cfg.action_time_start_s,
                g.leave_time_s or self.cfg.action_time_end_s,
            )
            for g in goals
        ]

    def _a_set_goal(self) -> None:
        cmd = self._pending_command
        goal = getattr(cmd, "goal", None)
        use_map = bool(getattr(cmd, "use_map", True))
        if goal is None:
            return
        self.run = TourRun("navigate_to", [TourGoal("goal", goal[0], goal[1])], use_map=use_map)

    def _a_next_goal(self) -> None:
        self.end_navigation()
        run = self.run
        if run is None or run.finished:
            self.fire("tour_done")
            return
        if run.failed:
            self.ports.incident("tour", run.failed, severity="error", where=None, code=ERR_TOUR)
            run.finished = True
            self.fire("tour_failed", detail=run.failed)
            return
        if self.pose is None:
            # A base that is still sends its pose on change and every idle_period_s: wait
            # for it (bounded) rather than fail a tour started a moment too soon.
            self.awaiting_pose = True
            self.detail = "waiting for the base's first pose"
            self.alarm("first_pose", FIRST_POSE_WAIT_S, 1)
            return
        run.skip_reached(self.pose[0], self.pose[1], self.cfg.goal_margin_m)
        goal = run.current
        if goal is None:
            self.fire("tour_done")
            return
        self.fire("goal_ready" if run.use_map else "goal_free", detail=f"to {goal.id}")

    def first_pose(self) -> None:
        """The pose a tour start waited for came: on with the first goal."""
        if self.awaiting_pose:
            self.awaiting_pose = False
            self.cancel("first_pose")
            if self.state_name() == "guide":  # not stopped or taken over meanwhile
                self._a_next_goal()

    def alarm_first_pose(self) -> None:
        if self.awaiting_pose and self.run is not None and self.state_name() == "guide":
            self.awaiting_pose = False
            self.run.failed = f"no pose from the base in {FIRST_POSE_WAIT_S:.0f} s"
            self.run.finished = True
            self.ports.incident(
                "tour", self.run.failed, severity="error", where=None, code=ERR_TOUR
            )
            self.fire("tour_failed", detail=self.run.failed)

    def _begin_goal(self) -> TourGoal | None:
        run = self.run
        goal = run.current if run else None
        if goal is None or self.pose is None:
            return None
        assert run is not None
        run.record.status = ACTIVE
        # Back on the same goal after a blocked spell: its action may have started already.
        if self.timing is None or self._timing_index != run.index:
            self.timing = GoalTiming(
                goal.action_time_s, goal.leave_time_s, self.cfg.arrival_estimate_error_s
            )
            self._timing_index = run.index
        return goal

    def _a_navigate_with_map(self) -> None:
        if self.lost_before_leg():
            return
        goal = self._begin_goal()
        if goal is None:
            self.fire("fault", detail="navigation without a goal or a pose")
            return
        plan = self._plan((goal.x_m, goal.y_m))
        if plan is None:
            self.fire("no_map")
            return
        if plan.status == PLAN_START_BLOCKED:
            # The robot stands in an obstacle's safety band (a visitor pushed it
            # there, or the pose came out there): no goal is reachable from here,
            # so not this one's fault. Blocked: ask, escape, replan, give up.
            self.fire("blocked", detail=f"{goal.id}: {plan.status} {plan.reason}".strip())
            return
        if plan.status != PLAN_OK:
            self.detail = f"{goal.id}: {plan.status} {plan.reason}".strip()
            self.fire("unreachable")
            return
        self._start_leg((goal.x_m, goal.y_m), plan)

    def _a_navigate_free(self) -> None:
        if self.lost_before_leg():
            return
        goal = self._begin_goal()
        if goal is None:
            self.fire("fault", detail="navigation without a goal or a pose")
            return
        self._start_leg((goal.x_m, goal.y_m), None)

    def _a_start_goal_action(self) -> None:
        t = self.timing
        run = self.run
        if t is None or run is None or run.current is None or t.action_started_s is not None:
            return
        now = self.ports.now()
        t.started(now)
        run.record.action_started_s = now
        goal = run.current
        if goal.sound_id:
            self.goal_sound_request = self.next_sound_request()
            self.ports.play_sound(self.goal_sound_request, goal.sound_id)
            self.alarm("sound_timeout", self.cfg.sound_timeout_s, 1)
        else:
            t.duration_s = 0.0
            run.record.action_s = 0.0
        self._schedule_leave()

    def on_sound_duration(self, request_id: int, duration_s: float, error: str) -> None:
        t = self.timing
        if request_id != self.goal_sound_request or t is None or t.duration_s is not None:
            return
        self.cancel("sound_timeout")
        t.duration_s = max(0.0, duration_s)
        if self.run and self.run.current:
            self.run.record.action_s = t.duration_s
        if error:
            self.detail = f"sound: {error}"
        self._schedule_leave()

    def alarm_sound_timeout(self) -> None:
        self.on_sound_duration(self.goal_sound_request, 0.0, "no duration from the sound service")

    def _a_at_goal(self) -> None:
        t = self.timing
        if t is None or self.run is None:
            return
        now = self.ports.now()
        t.arrived(now)
        self.run.record.arrived_s = now
        self.cancel("watchdog")
        start_at = t.action_start_at()
        if start_at is not None:
            if start_at <= now + 1e-9:
                self.fire("action_due")
            else:
                self.alarm("action_due", start_at - now, 1)
        self._schedule_leave()

    def alarm_action_due(self) -> None:
        self.fire("action_due")

    def _schedule_leave(self) -> None:
        t = self.timing
        if t is None or self.leave_scheduled:
            return
        leave_at = t.leave_at()
        if leave_at is None:
            return
        self.leave_scheduled = True
        now = self.ports.now()
        if leave_at <= now + 1e-9:
            self.fire("leave")
        else:
            self.alarm("leave", leave_at - now, 1)

    def alarm_leave(self) -> None:
        self.fire("leave")

    def _a_leave_goal(self) -> None:
        if self.run and self.run.current:
            self.run.close_current(REACHED, self.ports.now())
        self._after_goal()

    def _after_goal(self) -> None:
        self._restore_safety()
        self.blocked_attempts = 0
        self.timing = None

    def _a_skip_goal(self) -> None:
        goal = self.run.current if self.run else None
        if goal is not None and self.run is not None:
            self.ports.incident(
                "unreachable",
                f"goal '{goal.id}' unreachable ({self.detail}); going on with the next one",
                severity="warning",
                where=(goal.x_m, goal.y_m),
                code=ERR_UNREACHABLE,
            )
            self.run.close_current(UNREACHABLE)
        self._after_goal()

    def _a_give_up_goal(self) -> None:
        goal = self.run.current if self.run else None
        if goal is not None and self.run is not None:
            self.ports.incident(
                "blocked",
                f"blocked on the way to '{goal.id}' ({self.detail}); skipping it",
                severity="warning",
                where=self.pose[:2] if self.pose else None,
                code=ERR_BLOCKED,
            )
            self.run.close_current(UNREACHABLE)
        self._after_goal()

    def _a_finish_tour(self) -> None:
        run = self.run
        if run is None:
            return
        run.finished = True
        reached = sum(r.status == REACHED for r in run.records)
        self.detail = f"tour {run.tour_id} finished: {reached}/{len(run.records)} reached"
