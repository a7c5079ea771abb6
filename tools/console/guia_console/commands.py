"""The console's commands as words -> brain.v1.Command fields. No mesh here.

The same words drive the scripting mode (`guia-console send guide`) and the
TUI's command line, so both say exactly the same things to the brain.

    >>> parse_command(["pose", "1.5", "2", "90"]).set_pose.pose.yaw_rad
    1.5707963267948966
"""

from __future__ import annotations

import math

from guia.base.v1 import base_pb2
from guia.brain.v1 import brain_pb2

#: The nine moves and stop, by the word the console uses for each.
MOVES: dict[str, int] = {
    "stop": base_pb2.TELEOP_MOVE_STOP,
    "forward": base_pb2.TELEOP_MOVE_FORWARD,
    "back": base_pb2.TELEOP_MOVE_BACK,
    "forward-left": base_pb2.TELEOP_MOVE_FORWARD_LEFT,
    "forward-right": base_pb2.TELEOP_MOVE_FORWARD_RIGHT,
    "back-left": base_pb2.TELEOP_MOVE_BACK_LEFT,
    "back-right": base_pb2.TELEOP_MOVE_BACK_RIGHT,
    "spin-left": base_pb2.TELEOP_MOVE_SPIN_LEFT,
    "spin-right": base_pb2.TELEOP_MOVE_SPIN_RIGHT,
}

USAGE = """\
commands:
  user | auto                     switch to user (teleop) or automatic mode
  pose X Y [YAW_DEG]              set the robot's pose (metres, degrees ccw from +x):
                                  the localizer starts again around it
  relocalize                      global localization: the localizer looks for the
                                  robot over the whole map
  guide [TOUR_PATH]               start the guided tour (the map's tour if no path)
  presentation [NAME]             start the presentation
  goto X Y [--no-map]             navigate to a point (with the map, or free)
  teleop MOVE [SPEED_FRACTION]    one teleop move: stop forward back forward-left
                                  forward-right back-left back-right spin-left spin-right
  stop [REASON]                   stop everything now"""


class CommandError(ValueError):
    """The words do not make a command; the message says which word and why."""


def _number(word: str, what: str) -> float:
    try:
        value = float(word)
    except ValueError:
        raise CommandError(f"{what} must be a number, got {word!r}") from None
    if not math.isfinite(value):
        raise CommandError(f"{what} must be finite, got {word!r}")
    return value


def _arity(words: list[str], low: int, high: int) -> None:
    n = len(words) - 1
    if not low <= n <= high:
        want = f"{low}" if low == high else f"{low} to {high}"
        raise CommandError(f"{words[0]!r} takes {want} argument(s), got {n}\n{USAGE}")


def teleop(move: int, *, speed_fraction: float = 0.0, source: str = "") -> brain_pb2.Command:
    """A teleop command (speed fraction 0 means the base's full teleop speed)."""
    cmd = brain_pb2.Command()
    cmd.teleop.CopyFrom(
        base_pb2.TeleopCommand(move=move, speed_fraction=speed_fraction, source=source)  # type: ignore[arg-type]
    )
    return cmd


def set_pose(x_m: float, y_m: float, yaw_rad: float) -> brain_pb2.Command:
    cmd = brain_pb2.Command()
    cmd.set_pose.pose.x_m, cmd.set_pose.pose.y_m = x_m, y_m
    cmd.set_pose.pose.yaw_rad = yaw_rad
    cmd.set_pose.pose.frame = "map"
    return cmd


def relocalize() -> brain_pb2.Command:
    """Global localization, through the brain (it tells the localizer)."""
    cmd = brain_pb2.Command()
    cmd.relocalize.SetInParent()
    return cmd


def set_mode(mode: int) -> brain_pb2.Command:
    cmd = brain_pb2.Command()
    cmd.set_mode.mode = mode  # type: ignore[assignment]
    return cmd


def parse_command(words: list[str]) -> brain_pb2.Command:
    """The Command the words ask for (console_id, seq and stamp are filled in by the sender).

    Raises CommandError naming the bad word.
    """
    if not words:
        raise CommandError(f"no command given\n{USAGE}")
    verb, args = words[0].lower(), words[1:]
    cmd = brain_pb2.Command()
    if verb in ("user", "auto", "automatic"):
        _arity(words, 0, 0)
        return set_mode(brain_pb2.MODE_USER if verb == "user" else brain_pb2.MODE_AUTOMATIC)
    if verb == "pose":
        _arity(words, 2, 3)
        x, y = _number(args[0], "X"), _number(args[1], "Y")
        yaw_deg = _number(args[2], "YAW_DEG") if len(args) == 3 else 0.0
        return set_pose(x, y, math.radians(yaw_deg))
    if verb == "relocalize":
        _arity(words, 0, 0)
        return relocalize()
    if verb == "guide":
        _arity(words, 0, 1)
        cmd.start_guide.tour_path = args[0] if args else ""
        return cmd
    if verb == "presentation":
        _arity(words, 0, 1)
        cmd.start_presentation.name = args[0] if args else ""
        return cmd
    if verb == "goto":
        _arity(words, 2, 3)
        use_map = True
        if len(args) == 3:
            if args[2] != "--no-map":
                raise CommandError(f"goto: unknown option {args[2]!r} (only --no-map)")
            use_map = False
        cmd.navigate_to.goal.x_m = _number(args[0], "X")
        cmd.navigate_to.goal.y_m = _number(args[1], "Y")
        cmd.navigate_to.use_map = use_map
        return cmd
    if verb == "teleop":
        _arity(words, 1, 2)
        move = MOVES.get(args[0].lower())
        if move is None:
            raise CommandError(f"teleop: unknown move {args[0]!r}; moves: {', '.join(MOVES)}")
        speed = _number(args[1], "SPEED_FRACTION") if len(args) == 2 else 0.0
        if not 0.0 <= speed <= 1.0:
            raise CommandError(f"teleop: SPEED_FRACTION must be in [0, 1], got {speed}")
        return teleop(move, speed_fraction=speed)
    if verb == "stop":
        cmd.stop.reason = " ".join(args) or "console"
        return cmd
    raise CommandError(f"unknown command {words[0]!r}\n{USAGE}")


def describe(cmd: brain_pb2.Command) -> str:
    """A short human description of a command (for the console's log)."""
    which = cmd.WhichOneof("command")
    if which == "teleop":
        name = base_pb2.TeleopMove.Name(cmd.teleop.move).removeprefix("TELEOP_MOVE_").lower()
        return f"teleop {name.replace('_', '-')}"
    if which == "set_mode":
        return f"mode {brain_pb2.Mode.Name(cmd.set_mode.mode).removeprefix('MODE_').lower()}"
    if which == "set_pose":
        p = cmd.set_pose.pose
        return f"pose {p.x_m:.2f} {p.y_m:.2f} {math.degrees(p.yaw_rad):.0f}°"
    if which == "relocalize":
        return "relocalize"
    if which == "navigate_to":
        g = cmd.navigate_to
        return f"goto {g.goal.x_m:.2f} {g.goal.y_m:.2f}{'' if g.use_map else ' (no map)'}"
    if which == "start_guide":
        return f"guide {cmd.start_guide.tour_path}".rstrip()
    if which == "start_presentation":
        return f"presentation {cmd.start_presentation.name}".rstrip()
    if which == "stop":
        return "stop"
    return "empty command"
