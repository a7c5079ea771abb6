"""Teleop safety: refuse a move that would drive into a sensed obstacle."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

# Teleop moves by name (base.v1.TeleopMove without the prefix) and their
# direction of travel: +1 forward, -1 back, 0 turning on the spot / stop.
MOVE_DIRECTIONS = {
    "stop": 0,
    "forward": 1,
    "back": -1,
    "forward_left": 1,
    "forward_right": 1,
    "back_left": -1,
    "back_right": -1,
    "spin_left": 0,
    "spin_right": 0,
}


@dataclass(frozen=True)
class Obstacle:
    x_m: float
    y_m: float
    radius_m: float


def _angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2 * math.pi) - math.pi


def nearest_in_path(
    move: str,
    *,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    obstacles: Iterable[Obstacle],
    robot_radius_m: float,
    cone_rad: float,
    touching_blocks: bool = True,
) -> float | None:
    """Clearance (m, robot edge to obstacle edge) of the nearest obstacle within
    `cone_rad` of the direction of travel of `move`; None if none or no travel.
    With `touching_blocks`, an obstacle touching the robot counts whatever its bearing."""
    direction = MOVE_DIRECTIONS[move]
    if direction == 0:
        return None
    heading = yaw_rad if direction > 0 else yaw_rad + math.pi
    nearest: float | None = None
    for ob in obstacles:
        dx, dy = ob.x_m - x_m, ob.y_m - y_m
        centre = math.hypot(dx, dy)
        clearance = centre - ob.radius_m - robot_radius_m
        # An obstacle touching the robot counts whatever its bearing.
        inside = touching_blocks and clearance <= 0
        if not inside and abs(_angle_diff(math.atan2(dy, dx), heading)) > cone_rad:
            continue
        clearance = max(0.0, clearance)
        if nearest is None or clearance < nearest:
            nearest = clearance
    return nearest


def refuse_reason(
    move: str,
    *,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    obstacles: Iterable[Obstacle],
    robot_radius_m: float,
    min_clearance_m: float,
    cone_rad: float,
) -> str | None:
    """Why `move` is unsafe ("obstacle ahead at 0.32 m"), or None when it is fine."""
    clearance = nearest_in_path(
        move,
        x_m=x_m,
        y_m=y_m,
        yaw_rad=yaw_rad,
        obstacles=obstacles,
        robot_radius_m=robot_radius_m,
        cone_rad=cone_rad,
    )
    if clearance is None or clearance >= min_clearance_m:
        return None
    where = "ahead" if MOVE_DIRECTIONS[move] > 0 else "behind"
    return f"obstacle {where} at {clearance:.2f} m (minimum {min_clearance_m:.2f} m)"


def escape_move(
    *,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    obstacles: list[Obstacle],
    robot_radius_m: float,
    min_clearance_m: float,
    cone_rad: float,
) -> str:
    """The move that gets the robot away from what blocks it: away from the
    nearest obstacle (back if it is ahead, forward if behind) when that way is
    clear, else the other way, else spin on the spot."""
    nearest = min(
        obstacles,
        key=lambda o: math.hypot(o.x_m - x_m, o.y_m - y_m) - o.radius_m,
        default=None,
    )
    ahead = (
        nearest is None
        or abs(_angle_diff(math.atan2(nearest.y_m - y_m, nearest.x_m - x_m), yaw_rad)) < math.pi / 2
    )
    for move in ("back", "forward") if ahead else ("forward", "back"):
        clearance = nearest_in_path(
            move,
            x_m=x_m,
            y_m=y_m,
            yaw_rad=yaw_rad,
            obstacles=obstacles,
            robot_radius_m=robot_radius_m,
            cone_rad=cone_rad,
            touching_blocks=False,
        )
        if clearance is None or clearance >= min_clearance_m:
            return move
    return "spin_left"
