"""The brain's recovery actions: blocked (ask to pass, wait, escape, replan,
give up) and battery (suspend the tour, go and charge, resume).

A mixin of `core.Brain`, on top of `actions.NavigationActions`.
"""

from __future__ import annotations

import math

from .actions import NavigationActions
from .codes import ERR_CHARGER
from .ports import PLAN_OK
from .safety import escape_move
from .tour import ACTIVE, PENDING, REACHED


class RecoveryActions(NavigationActions):
    # --- blocked --------------------------------------------------------------

    def _a_ask_to_pass(self) -> None:
        self.bump_generation()
        self.leg_goal = None
        self.ports.stop_base("blocked")
        self.blocked_attempts += 1
        if self.blocked_attempts > self.cfg.max_blocked_attempts:
            self.fire("give_up")
            return
        if self.cfg.blocked_sound:
            self.ports.play_sound(self.next_sound_request(), self.cfg.blocked_sound)
        self.alarm("blocked_wait", self.cfg.blocked_wait_s, 1)

    def alarm_blocked_wait(self) -> None:
        self.fire("escape")

    def _a_escape(self) -> None:
        move = "back"
        if self.pose is not None:
            x, y, yaw = self.pose
            move = escape_move(
                x_m=x,
                y_m=y,
                yaw_rad=yaw,
                obstacles=list(getattr(self, "obstacles", [])),
                robot_radius_m=self.cfg.robot_radius_m,
                min_clearance_m=self.cfg.teleop_min_clearance_m,
                cone_rad=self.cfg.teleop_cone_rad,
            )
        self._escape_move = move
        self.ports.teleop(move, self.cfg.escape_speed_fraction)
        self.alarm("escape_tick", max(0.05, self.cfg.teleop_timeout_s / 2), 0)
        self.alarm("escape_done", self.cfg.escape_s, 1)

    def alarm_escape_tick(self) -> None:
        self.ports.teleop(self._escape_move, self.cfg.escape_speed_fraction)

    def alarm_escape_done(self) -> None:
        self.cancel("escape_tick")
        self.ports.teleop("stop", 1.0)
        use_map = self.run.use_map if self.run else True
        self.fire("retry" if use_map else "retry_free", detail="retrying after blocked")

    # --- battery and charging ---------------------------------------------------

    def _a_suspend_tour(self) -> None:
        self.ports.preempt("charge", "battery low")
        self.ports.stop_base("battery low")
        self.end_navigation()
        if self.run and self.run.current and self.run.record.status == ACTIVE:
            rec = self.run.record
            if rec.arrived_s is not None:
                # Already there (waiting at it): it counts as reached; on with the next one.
                self.run.close_current(REACHED, self.ports.now())
            else:
                rec.status = PENDING
                rec.action_started_s = rec.action_s = None
        self._restore_safety()
        self.timing = None
        self.charge_attempts = 0
        if self.cfg.battery_sound:
            self.ports.play_sound(self.next_sound_request(), self.cfg.battery_sound)

    def _a_go_charge(self) -> None:
        if self.lost_before_leg():
            return
        self.bump_generation()
        self.at_charger = False
        self.charge_attempts += 1
        if self.pose is None or self.charge_attempts > self.cfg.max_blocked_attempts + 1:
            self.detail = "cannot reach the charging station"
            self.fire("unreachable")
            return
        charger = (self.cfg.charger_x_m, self.cfg.charger_y_m)
        if math.dist(self.pose[:2], charger) <= self.cfg.goal_margin_m:
            self.leg_goal = charger
            self.fire("arrived")
            return
        plan = self._plan(charger)
        if plan is None or plan.status != PLAN_OK:
            why = plan.status if plan else self.detail
            self.ports.incident(
                "charger_unreachable",
                f"no path to the charging station: {why}",
                severity="error",
                where=charger,
                code=ERR_CHARGER,
            )
            self.detail = "no path to the charging station"
            self.fire("unreachable")
            return
        self._start_leg(charger, plan)

    def _a_charge(self) -> None:
        self.bump_generation()
        self.leg_goal = None
        self.at_charger = True
        self._no_charge_reported = False
        self.ports.stop_base("charging")
        self._restore_safety()
        self.detail = "charging"

    def _a_resume_tour(self) -> None:
        self.charge_attempts = 0
        self.detail = "charged; resuming the tour"
