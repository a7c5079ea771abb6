"""The brain: events in, the state machine decides, actions out (seed "Cerebro").

Every input (a console command, the pose, the local planner's status, a
timer alarm, a sound's duration, the battery) is an event; events become
transitions of the configured machine (`machine.toml`), and the machine
names the actions to run. The actions are the methods `_a_<name>` below:
the seed's "tabla de acciones". Single-threaded: the adapter calls these
methods from one worker thread. No transport here: everything goes through
`Ports`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .codes import ERR_BUMPER, ERR_CHARGER, ERR_FAULT, ERR_LOST, ERR_REFUSED, ERR_UNSAFE
from .config import BrainConfig
from .machine import Machine, load_machine
from .ports import Ports, StateReport
from .presentation_actions import PresentationActions
from .presentation_file import Step, load_presentations
from .progress import snapshot as progress_snapshot
from .recovery import RecoveryActions
from .restarts import RestartActions
from .safety import MOVE_DIRECTIONS, Obstacle, refuse_reason
from .timing import remaining_path_m

# Every event the brain fires; a machine file may only name these.
TRANSITIONS = {
    # commands
    "user_mode",
    "auto_mode",
    "start_guide",
    "start_presentation",
    "navigate_map",
    "navigate_free",
    "stop",
    "teleop",
    "set_pose",
    "relocalize",
    # guide and navigation
    "goal_ready",
    "goal_free",
    "tour_done",
    "tour_failed",
    "action_due",
    "arrived",
    "leave",
    "blocked",
    "unreachable",
    "no_map",
    # blocked
    "escape",
    "retry",
    "retry_free",
    "give_up",
    # battery
    "battery_low",
    "charged",
    # localization
    "lost",
    "found",
    # others
    "presentation_done",
    "fault",
    # a restarted brain going on with its saved tour
    "resume",
}


# Localizer modes no one may drive on.
LOST_MODES = {"lost", "relocalizing"}


@dataclass
class Command:
    """A console command in plain terms (the adapter converts brain.v1.Command)."""

    console_id: str
    seq: int
    # set_mode, set_pose, relocalize, start_guide, start_presentation, navigate_to, stop, teleop
    kind: str
    user_mode: bool = False
    pose: tuple[float, float, float] | None = None
    tour_path: str = ""
    name: str = ""
    goal: tuple[float, float] | None = None
    use_map: bool = True
    move: str = ""
    speed_fraction: float = 1.0
    reason: str = ""
    #: When the console sent it: a resend carries the same stamp, a new command another.
    stamp_s: float = 0.0


class Brain(RecoveryActions, PresentationActions, RestartActions):
    """The brain's core. Feed it events with the `on_*` methods."""

    def __init__(self, cfg: BrainConfig, ports: Ports, machine: Machine | None = None):
        self.cfg = cfg
        self.ports = ports
        self.machine = machine or load_machine(
            cfg.machine, actions=self.action_names(), transitions=TRANSITIONS
        )
        self.presentations = load_presentations(cfg.presentations)
        self.pose: tuple[float, float, float] | None = None
        self.speed_m_s = 0.0
        self.obstacles: list[Obstacle] = []
        self.battery: float | None = None
        # The localizer's mode ("tracking", "lost", "relocalizing", "odometry"; "" before
        # it said): the brain drives only on a pose the localizer vouches for.
        self.localization = ""
        self.charging_now = False
        self.detail = ""
        self._pending_command: Command | None = None
        # The last command of each console and its answer: the same command resent
        # (same seq and stamp: its ack was slow, or lost) gets that answer again and
        # is not carried out twice.
        self._answered: dict[str, tuple[Command, tuple[bool, str, int]]] = {}
        self._last_teleop: tuple[str, float] | None = None
        self._bumped = False
        self._presentation: list[Step] = []
        self._present_index = 0
        self._present_move = "stop"
        self.init_navigation()
        self.init_restarts()
        self._run_entry(self.machine.states[self.machine.current].action)
        self.publish()

    # --- the action table ---------------------------------------------------

    @classmethod
    def action_names(cls) -> set[str]:
        return {name[3:] for name in dir(cls) if name.startswith("_a_")}

    def _run_action(self, name: str) -> None:
        if name != "none":
            getattr(self, "_a_" + name)()

    def _run_entry(self, name: str) -> None:
        self._run_action(name)

    def fire(self, transition: str, detail: str | None = None) -> bool:
        """Fire a transition; False when the current state does not accept it."""
        step = self.machine.fire(transition)
        if step is None:
            return False
        if detail is not None:
            self.detail = detail
        self.ports_log(f"{step.from_state} --{transition}--> {step.to_state}")
        self._run_action(step.transition_action)
        if step.entry_action is not None:
            self._run_entry(step.entry_action)
        self.publish()
        return True

    def ports_log(self, message: str) -> None:
        log = getattr(self.ports, "log", None)
        if log is not None:
            log(message)

    @property
    def state(self) -> str:
        return self.machine.current

    def state_name(self) -> str:
        return self.machine.current

    @property
    def user_mode(self) -> bool:
        return self.machine.states[self.state].action == "enter_user"

    def publish(self) -> None:
        run = self.run
        goal = run.current if run else None
        self.ports.publish_state(
            StateReport(
                state=self.state,
                user_mode=self.user_mode,
                tour_id=run.tour_id if run else "",
                goal_id=goal.id if goal else "",
                goal_index=run.index if run else 0,
                goal_count=len(run.goals) if run else 0,
                detail=self.detail,
                records=list(run.records) if run else [],
                tour_finished=bool(run and run.finished),
                tour_completed=bool(run and run.finished and not run.failed),
                localization=self.localization,
                missing_services=self.missing_services(),
            )
        )

    def progress(self) -> dict[str, Any] | None:
        """What to save for a restart to go on from (None: nothing to resume)."""
        return progress_snapshot(self.run, state=self.state, leg_goal_id=self.leg_goal_id)

    # --- commands -------------------------------------------------------------

    def on_command(self, cmd: Command) -> None:
        last = self._answered.get(cmd.console_id)
        if cmd.seq and last is not None and last[0] == cmd:
            answer = last[1]
        else:
            answer = self._command(cmd)
            self._answered[cmd.console_id] = (cmd, answer)
        self.ports.ack(cmd.console_id, cmd.seq, *answer)

    def _command(self, cmd: Command) -> tuple[bool, str, int]:
        if cmd.kind == "empty":
            return False, "empty command (no command field set)", ERR_REFUSED
        if cmd.kind == "bad_mode":
            return False, "set_mode without a mode (MODE_UNSPECIFIED)", ERR_REFUSED
        if cmd.kind == "set_mode":
            transition = "user_mode" if cmd.user_mode else "auto_mode"
        elif cmd.kind == "navigate_to":
            if cmd.goal is None:
                return False, "navigate_to without a goal", ERR_REFUSED
            transition = "navigate_map" if cmd.use_map else "navigate_free"
        elif cmd.kind == "set_pose" and cmd.pose is None:
            return False, "set_pose without a pose", ERR_REFUSED
        elif cmd.kind == "teleop" and cmd.move not in MOVE_DIRECTIONS:
            return False, f"unknown teleop move '{cmd.move}'", ERR_REFUSED
        elif cmd.kind not in TRANSITIONS:
            return False, f"unknown command '{cmd.kind}'", ERR_REFUSED
        else:
            transition = cmd.kind
        if not self.machine.accepts(transition):
            if transition == "teleop":
                return False, f"not in user mode (state '{self.state}')", ERR_REFUSED
            accepts = ", ".join(self.machine.accepted())
            return (
                False,
                f"state '{self.state}' does not accept '{transition}' (accepts: {accepts})",
                ERR_REFUSED,
            )
        if transition == "teleop" and self.pose is not None:
            x, y, yaw = self.pose
            why = refuse_reason(
                cmd.move,
                x_m=x,
                y_m=y,
                yaw_rad=yaw,
                obstacles=self.obstacles,
                robot_radius_m=self.cfg.robot_radius_m,
                min_clearance_m=self.cfg.teleop_min_clearance_m,
                cone_rad=self.cfg.teleop_cone_rad,
            )
            if why is not None:
                self.ports.stop_base("teleop refused: " + why)
                return False, why, ERR_UNSAFE
        self._pending_command = cmd
        try:
            self.fire(transition, detail=f"{cmd.kind} from {cmd.console_id or 'console'}")
        finally:
            self._pending_command = None
        return True, "", 0

    # --- sensor events ----------------------------------------------------

    def on_pose(self, x_m: float, y_m: float, yaw_rad: float, stamp_s: float) -> None:
        if self.pose is not None and self._pose_stamp is not None:
            dt = stamp_s - self._pose_stamp
            if dt > 0:
                step = math.hypot(x_m - self.pose[0], y_m - self.pose[1])
                self.speed_m_s = 0.7 * self.speed_m_s + 0.3 * (step / dt)
        self.pose = (x_m, y_m, yaw_rad)
        self._pose_stamp = stamp_s
        self.first_pose()
        self.navigation_pose()

    @property
    def localized(self) -> bool:
        """The pose is good to drive on (or nobody said otherwise yet)."""
        return self.localization not in LOST_MODES

    def on_localization(self, mode: str, reason: str) -> None:
        """The localizer's mode changed: a lost robot stops where it is until found."""
        if mode == self.localization:
            return
        self.localization = mode
        if mode in LOST_MODES:
            # Not at a goal doing its action: that one ends first, and the next
            # leg does not start while lost (`lost_before_leg`).
            if not self.leg_arrived:
                self.fire("lost", detail=f"localizer {mode}: {reason}")
        else:
            self.fire("found", detail=f"localizer {mode}: {reason}")
        self.publish()

    def lost_before_leg(self) -> bool:
        """At the start of a leg: True (and into `lost`) when the localizer has lost the robot."""
        if self.localized:
            return False
        self.fire("lost", detail=f"localizer {self.localization}: not starting the leg")
        return True

    def on_obstacles(self, obstacles: list[Obstacle]) -> None:
        self.obstacles = obstacles
        # A forward teleop still running into an obstacle that appeared: stop it.
        if self.user_mode and self._last_teleop and self.pose is not None:
            move, at = self._last_teleop
            if self.ports.now() - at <= self.cfg.teleop_timeout_s:
                x, y, yaw = self.pose
                why = refuse_reason(
                    move,
                    x_m=x,
                    y_m=y,
                    yaw_rad=yaw,
                    obstacles=obstacles,
                    robot_radius_m=self.cfg.robot_radius_m,
                    min_clearance_m=self.cfg.teleop_min_clearance_m,
                    cone_rad=self.cfg.teleop_cone_rad,
                )
                if why is not None:
                    self._last_teleop = None
                    self.ports.stop_base("teleop stopped: " + why)
                    self.ports.incident(
                        "teleop_stopped", why, severity="warning", where=(x, y), code=ERR_UNSAFE
                    )

    def on_bumpers(self, pressed: list[bool]) -> None:
        """A bumper pressed: stop at once; while navigating it counts as blocked."""
        hit = [i for i, p in enumerate(pressed) if p]
        if not hit:
            self._bumped = False
            return
        if self._bumped:
            return  # the same contact, still pressed
        self._bumped = True
        self.ports.stop_base(f"bumper {hit} pressed")
        self._last_teleop = None
        self.ports.incident(
            "bumper",
            f"bumper(s) {hit} pressed in state '{self.state}'",
            severity="warning",
            where=self.pose[:2] if self.pose else None,
            code=ERR_BUMPER,
        )
        if self.leg_goal is not None:
            self.fire("blocked", detail=f"bumper {hit} pressed")

    def on_battery(self, fraction: float, charging: bool) -> None:
        self.battery = fraction
        self.charging_now = charging
        low = self.machine.states[self.state].transitions.get("battery_low")
        # Only where the machine leaves the state for it (the charging state keeps it internal).
        if fraction < self.cfg.battery_low_fraction and low is not None and low.next_state:
            self.ports.incident(
                "battery_low",
                f"battery at {fraction:.0%}, going to charge",
                severity="warning",
                where=self.pose[:2] if self.pose else None,
                code=0,
            )
            self.fire("battery_low", detail=f"battery {fraction:.0%}")
        elif self.at_charger and not charging and not self._no_charge_reported:
            self._no_charge_reported = True
            self.ports.incident(
                "not_charging",
                "at the charging station but the base reports no charging "
                f"(charger_x_m/charger_y_m = {self.cfg.charger_x_m}, {self.cfg.charger_y_m}?)",
                severity="warning",
                where=(self.cfg.charger_x_m, self.cfg.charger_y_m),
                code=ERR_CHARGER,
            )
        if self.at_charger and fraction >= self.cfg.battery_full_fraction:
            self.at_charger = False
            self.charges += 1
            self.fire("charged", detail=f"charged to {fraction:.0%}")

    # --- entry actions of the simple states -----------------------------------

    def _a_idle(self) -> None:
        self.end_navigation()

    def _a_enter_user(self) -> None:
        self.end_navigation()
        self._last_teleop = None

    def _a_report_error(self) -> None:
        self.end_navigation()
        self.ports.stop_base("error: " + self.detail)
        self.ports.incident(
            "brain_error", self.detail or "error", severity="error", where=None, code=ERR_FAULT
        )

    # --- transition actions of commands ---------------------------------------

    def _a_preempt(self) -> None:
        # The seed's interrupt when the user takes control: planners and base stop at once.
        self.ports.preempt("user_takeover", self.detail)
        self.ports.stop_base("user takeover")
        self.ports.stop_sound("user takeover")
        self.end_navigation()
        if self.run and not self.run.finished:
            self.run.finished = True
            self.run.failed = "user takeover"
        self._presentation = []

    def _a_stop_all(self) -> None:
        self.ports.preempt("stop", self.detail)
        self.ports.stop_base("stop")
        self.ports.stop_sound("stop")
        self.end_navigation()
        if self.run and not self.run.finished:
            self.run.finished = True
            self.run.failed = "stopped"
        self._presentation = []

    def _a_set_pose(self) -> None:
        cmd = self._pending_command
        if cmd is not None and cmd.pose is not None:
            self.ports.set_pose(*cmd.pose)
            self.pose = cmd.pose

    def _a_relocalize(self) -> None:
        cmd = self._pending_command
        self.ports.relocalize(f"console:{cmd.console_id}" if cmd else "brain")

    def _a_lost(self) -> None:
        """Stop and ask for help: the robot does not drive on a pose nobody trusts."""
        self.end_navigation()
        self.ports.preempt("stop", "localization lost")
        self.ports.stop_base("localization lost")
        if self.cfg.lost_sound:
            self.ports.play_sound(self.next_sound_request(), self.cfg.lost_sound)
        self.ports.incident(
            "lost",
            f"{self.detail}; stopped, waiting to be found (set pose or relocalize)",
            severity="error",
            where=self.pose[:2] if self.pose else None,
            code=ERR_LOST,
        )

    def _a_teleop(self) -> None:
        cmd = self._pending_command
        if cmd is None:
            return
        fraction = cmd.speed_fraction if 0 < cmd.speed_fraction <= 1 else 1.0
        self.ports.teleop(cmd.move, fraction)
        self._last_teleop = (cmd.move, self.ports.now()) if cmd.move != "stop" else None

    def remaining_m(self) -> float:
        """Remaining path length of the current leg from the current pose."""
        if self.pose is None or not self.leg_waypoints:
            return math.inf
        return remaining_path_m(self.pose[:2], self.leg_waypoints)
