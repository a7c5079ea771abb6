"""What the brain does about restarts: its own, and those of the services it needs.

A mixin of `core.Brain`, on top of `actions.NavigationActions`:

- **The services** (`on_service`, from their liveliness tokens): the ones missing
  go in the state; a required one going or coming back is an incident
  (`service_gone`, `service_back`), a service that keeps going reported once.
  A local planner back while a leg is under way gets the leg's goal again
  (re-planned from where the robot is); a timer back gets the brain's pending
  alarms again.
- **Alarms lost** (`on_tick`, the adapter's own clock): an alarm overdue by
  `alarm_grace_s` (the timer service died with it, or its request went to no
  one) is handled here, so a tour never waits on an alarm that will not come.
- **The brain's own restart** (`on_start`): a preempt first, so nothing left
  over from before drives; then the saved progress (`progress.py`) is resumed
  when it is whole, recent and of this robot and tour, or ignored with a log
  line that says why.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .actions import NavigationActions
from .codes import ERR_SERVICE
from .ports import PLAN_OK, PortError
from .progress import KIND_TOUR, Progress, ProgressError, parse, restored_run, stale_reason
from .progress import tour_changed as progress_tour_changed
from .services import GONE, ServiceWatch
from .tour import TourRun

if TYPE_CHECKING:
    from .machine import Machine

# What a resumed tour needs up before it goes on (when they are among the required).
RESUME_NEEDS = ("map", "global_planner", "local_planner")


class RestartActions(NavigationActions):
    machine: Machine

    def ports_log(self, message: str) -> None:
        raise NotImplementedError

    def init_restarts(self) -> None:
        self.services = ServiceWatch(
            self.cfg.required_services,
            flap_count=self.cfg.service_flap_count,
            flap_window_s=self.cfg.service_flap_window_s,
        )
        self._resume: Progress | None = None
        self._resume_deadline_s = 0.0
        self._resume_run: TourRun | None = None

    @property
    def resume_pending(self) -> bool:
        """A saved tour is waiting to be resumed (its file is kept as it is meanwhile)."""
        return self._resume is not None

    # --- the services ---------------------------------------------------------

    def missing_services(self) -> list[str]:
        return self.services.missing()

    def on_service(self, name: str, up: bool) -> None:
        """A liveliness token `alive/<name>` came (`up`) or went."""
        change = self.services.update(name, up, self.ports.now())
        if change is None:
            return
        if change.what == GONE:
            if change.report:
                flapping = self.services.flapping(change.entry)
                self.ports.incident(
                    "service_gone",
                    f"{name} is gone (alive/{name}) in state '{self.state_name()}'"
                    + (
                        f"; it went {change.recent_gone} times in "
                        f"{self.cfg.service_flap_window_s:.0f} s: not reported again until it "
                        f"stays up {self.cfg.service_flap_window_s:.0f} s"
                        if flapping
                        else ""
                    ),
                    severity="warning",
                    where=self.pose[:2] if self.pose else None,
                    code=ERR_SERVICE,
                )
        else:
            if change.report:
                self.ports.incident(
                    "service_back",
                    f"{name} is back (alive/{name}) in state '{self.state_name()}'",
                    severity="info",
                    where=None,
                    code=0,
                )
            if name == "local_planner":
                self.resend_leg()
            elif name == "timer":
                self.rearm_alarms()
            self.try_resume()
        self.publish()

    def resend_leg(self) -> None:
        """The leg under way again, to a local planner that (re)started without it:
        re-planned from the pose (the old path if no plan comes), under a new goal id."""
        goal = self.leg_goal
        if goal is None or self.leg_arrived or self.pose is None:
            return
        plan = self.leg_plan
        if plan is not None:  # navigating with the map (else free navigation)
            try:
                fresh = self.ports.plan(self.pose[:2], goal)
            except PortError:
                fresh = None
            if fresh is not None and fresh.status == PLAN_OK:
                plan = fresh
        self.leg_goal_id += 1
        self.leg_plan = plan
        self.leg_waypoints = list(plan.waypoints) if plan else [self.pose[:2], goal]
        self._progress = (self.pose[0], self.pose[1], self.ports.now())
        self._best_remaining = None
        self._leg_global_replans = 0
        self.cancel("stopped")
        self.ports_log(f"local planner back: goal ({goal[0]:.2f}, {goal[1]:.2f}) sent again")
        self.ports.send_goal(self.leg_goal_id, goal, plan, self.cfg.goal_margin_m)

    def rearm_alarms(self) -> None:
        """A timer service that (re)started knows none of the brain's alarms: ask again."""
        now = self.ports.now()
        for timer_id, a in list(self._alarms.items()):
            if a.count == 1:
                self.ports.set_alarm(timer_id, max(a.due_s - now, 1e-3), 1)
            else:
                a.due_s = now + a.period_s
                self.ports.set_alarm(timer_id, a.period_s, a.count)

    def on_tick(self, now_s: float) -> None:
        """The adapter's own clock, every cycle: alarms the timer never sent are handled
        here; a resume waiting for services tries again."""
        grace = self.cfg.alarm_grace_s
        overdue = sorted(
            (a.due_s, tid) for tid, a in self._alarms.items() if now_s > a.due_s + grace
        )
        for due_s, timer_id in overdue:
            a = self._alarms.get(timer_id)
            if a is None or a.due_s != due_s:
                continue  # cancelled or moved by an alarm handled before it
            if not a.noted_late:
                a.noted_late = True
                self.ports_log(
                    f"alarm {timer_id} {now_s - due_s:.1f} s overdue (lost by the timer "
                    "service?): handled by the brain"
                )
            self.on_alarm(timer_id, a.count == 1)
            if self._alarms.get(timer_id) is a and a.due_s < now_s:
                a.due_s = now_s + a.period_s
        for entry in self.services.settled(now_s):
            self.ports.incident(
                "service_back",
                f"{entry} has stayed up {self.cfg.service_flap_window_s:.0f} s: reported again",
                severity="info",
                where=None,
                code=0,
            )
        if self._resume is not None:
            self.try_resume()

    # --- the brain's own restart ------------------------------------------------

    def on_start(
        self, saved: dict[str, Any] | None, wall_now_s: float, robot_id: str, read_error: str
    ) -> None:
        """The brain (re)started: `saved` is its progress file's JSON (None: no file),
        `read_error` why the file could not be read as JSON ("" if it could)."""
        # A local planner still holding a goal from before must not drive it now,
        # whether the tour resumes (its goal comes again) or not.
        self.ports.preempt("stop", "brain started")
        why = read_error
        progress = None
        if not why and saved is not None:
            try:
                progress = parse(saved)
            except ProgressError as err:
                why = f"corrupt ({err})"
        if progress is not None:
            why = (
                stale_reason(
                    progress,
                    wall_now_s=wall_now_s,
                    max_age_s=self.cfg.progress_max_age_s,
                    robot_id=robot_id,
                )
                or ""
            )
            if not why and not self.machine.accepts("resume"):
                why = f"the machine's state '{self.state_name()}' does not accept 'resume'"
        if why:
            self._not_resuming(why)
            return
        if progress is None:
            self.ports_log("no saved progress: starting idle")
            return
        self._resume = progress
        self._resume_deadline_s = self.ports.now() + self.cfg.resume_wait_s
        goal = progress.goals[progress.goal_index]
        self.ports_log(
            f"resuming tour '{progress.tour_id}' at goal {progress.goal_index + 1}/"
            f"{len(progress.goals)} ('{goal.id}'; was '{progress.state}')"
        )
        self.try_resume()
        self.publish()

    def _not_resuming(self, why: str) -> None:
        self._resume = None
        self.detail = f"saved progress ignored: {why}"
        self.ports_log(f"progress file ignored: {why}; starting idle")
        self.publish()

    def try_resume(self) -> None:
        """Go on with the saved tour once what it needs is up (or the wait is over)."""
        p = self._resume
        if p is None:
            return
        if self.state_name() != self.machine.initial:
            self._resume = None
            self.ports_log(f"not resuming: state '{self.state_name()}' was asked for meanwhile")
            return
        now = self.ports.now()
        required = {n for entry in self.services.entries for n in entry.names}
        waiting = [n for n in RESUME_NEEDS if n in required and not self.services.is_up(n)]
        late = now >= self._resume_deadline_s
        if waiting and not late:
            self.detail = f"resuming tour '{p.tour_id}' once {', '.join(waiting)} up"
            return
        goals = p.goals
        if p.kind == KIND_TOUR:
            try:
                tour = self.ports.fetch_tour(p.tour_path)
            except PortError as err:
                if not late:
                    self.detail = f"resuming tour '{p.tour_id}': no tour yet ({err})"
                    return
                self._not_resuming(
                    f"no tour from the map service in {self.cfg.resume_wait_s:.0f} s ({err})"
                )
                return
            changed = progress_tour_changed(p, tour.id, tour.goals)
            if changed:
                self._not_resuming(changed)
                return
            goals = self.tour_goals(tour.goals)
        self._resume = None
        run = restored_run(p, goals, now)
        if p.records[p.goal_index].action_started_s is not None:
            self.ports.stop_sound("brain restarted: on with the next goal")
        self.leg_goal_id = max(self.leg_goal_id, p.leg_goal_id) + 1
        self._resume_run = run
        self.fire(
            "resume",
            detail=f"resumed tour '{p.tour_id}' at goal {run.index + 1}/{len(run.goals)}",
        )

    def _a_restore_tour(self) -> None:
        self.run, self._resume_run = self._resume_run, None
