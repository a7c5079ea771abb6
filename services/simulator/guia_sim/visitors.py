"""Moving and appearing obstacles: visitors, carts, surprises, the seed's random mode.

- visitor: a person on a seeded random walk; most of its targets are spots in
  front of exhibits, where it stops for a while, as museum visitors do. It
  makes room for a robot that stays next to it, and steps aside at once when
  the robot asks to pass (`make_way`: the simulator hears its yield sound).
- cart: follows a scripted path (a cleaning cart), looping or once.
- surprise: a static obstacle that appears at `appear_s` (and may vanish).
- random: the seed's SimuEntorno mode: every period, with a probability, an
  obstacle appears near the robot; its nasty cases too: one inside the robot
  (a sensing phantom: reported by the sensors, not a body, so it never counts
  as a collision) or a ring of them around the robot.

Movers never walk into the robot or each other: they wait while the way is
taken, so any contact is the robot's doing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .scene import StaticScene


@dataclass
class Entity:
    id: int
    kind: str  # "visitor", "cart", "surprise", "random"
    x_m: float
    y_m: float
    radius_m: float
    speed_m_s: float = 0.0
    active: bool = True
    phantom: bool = False
    path: list[tuple[float, float]] = field(default_factory=list)
    loop: bool = True
    path_index: int = 0
    dwell_until_s: float = 0.0
    blocked_since_s: float = -1.0
    near_robot_since_s: float = -1.0
    target_is_exhibit: bool = False
    appear_s: float = 0.0
    vanish_s: float = math.inf


@dataclass(frozen=True)
class RandomMode:
    probability: float = 0.0
    period_s: float = 1.0
    lifetime_s: float = 10.0
    inside_fraction: float = 0.1
    surround_fraction: float = 0.05
    range_m: float = 2.0
    # The rest appear at least this far from the robot's rim (the seed: 5 cm, closer
    # than any base can brake; a moved chair does not teleport in front of it).
    min_gap_m: float = 0.05


@dataclass(frozen=True)
class VisitorParams:
    radius_m: float = 0.25
    speed_m_s: float = 0.5
    dwell_s: float = 8.0
    exhibit_bias: float = 0.7
    # People make room for the robot: closer than this gap for `patience_s`, they move off.
    yield_gap_m: float = 0.6
    patience_s: float = 2.0
    # Nobody steps closer than this to the robot (a moving robot needs room to brake).
    personal_gap_m: float = 0.4
    # Asked to let the robot pass (`Crowd.make_way`), those this near its rim step aside.
    hear_m: float = 1.5


class Crowd:
    """The crowd: every moving or appearing obstacle (visitors, carts, surprises,
    random); `step` is called at the crowd rate by the world."""

    def __init__(self, scene: StaticScene, rng: np.random.Generator) -> None:
        self.scene = scene
        self.rng = rng
        self.entities: list[Entity] = []
        self._next_id = 1
        self.visitor = VisitorParams()
        self.random_mode = RandomMode()
        self._next_random_s = 0.0
        self.version = 0  # bumps whenever any entity moves, appears or vanishes

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    # ----- population -----------------------------------------------------
    def add_visitors(self, count: int, params: VisitorParams, avoid: tuple[float, float, float]):
        """Place `count` visitors at random free spots away from `avoid` (x, y, radius)."""
        self.visitor = params
        for _ in range(count):
            spot = self._free_spot(params.radius_m, avoid)
            if spot is None:
                raise ValueError("no free room on the map to place another visitor")
            entity = Entity(self._new_id(), "visitor", spot[0], spot[1], params.radius_m)
            entity.speed_m_s = params.speed_m_s
            self._pick_target(entity, now_s=0.0)
            self.entities.append(entity)

    def add_cart(self, path, *, speed_m_s: float, radius_m: float, loop: bool) -> Entity:
        if len(path) < 2:
            raise ValueError("a cart path needs at least 2 points")
        entity = Entity(
            self._new_id(), "cart", path[0][0], path[0][1], radius_m, speed_m_s=speed_m_s
        )
        entity.path = [(float(x), float(y)) for x, y in path]
        entity.path_index = 1
        entity.loop = loop
        self.entities.append(entity)
        return entity

    def add_surprise(self, x_m, y_m, *, radius_m: float, appear_s=0.0, vanish_s=math.inf):
        entity = Entity(self._new_id(), "surprise", x_m, y_m, radius_m, active=False)
        entity.appear_s, entity.vanish_s = appear_s, vanish_s
        self.entities.append(entity)
        return entity

    def set_random_mode(self, mode: RandomMode) -> None:
        self.random_mode = mode
        self._next_random_s = mode.period_s

    # ----- dynamics -------------------------------------------------------
    def step(self, now_s: float, dt_s: float, robot: tuple[float, float, float]) -> None:
        """Advance every entity by `dt_s`; `robot` is the true (x, y, radius)."""
        changed = False
        for entity in self.entities:
            if entity.kind in ("surprise", "random"):
                changed |= self._timed(entity, now_s, robot)
            elif entity.kind == "visitor":
                changed |= self._walk(entity, now_s, dt_s, robot)
            elif entity.kind == "cart":
                changed |= self._drive(entity, dt_s, robot)
        before = len(self.entities)
        self.entities = [e for e in self.entities if e.kind != "random" or now_s < e.vanish_s]
        changed |= len(self.entities) != before
        mode = self.random_mode
        if mode.probability > 0 and now_s >= self._next_random_s:
            self._next_random_s += mode.period_s
            if self.rng.random() < mode.probability:
                self._spawn_random(now_s, robot)
                changed = True
        if changed:
            self.version += 1

    def _timed(self, entity: Entity, now_s: float, robot) -> bool:
        should = entity.appear_s <= now_s < entity.vanish_s
        if should and not entity.active and entity.kind == "surprise":
            # A body cannot appear where the robot stands: it waits until the robot is clear.
            if self._touches_robot(entity.x_m, entity.y_m, entity.radius_m, robot, 0.0):
                return False
        if should != entity.active:
            entity.active = should
            return True
        return False

    def _touches_robot(self, x, y, radius, robot, margin) -> bool:
        return math.hypot(x - robot[0], y - robot[1]) < radius + robot[2] + margin

    def _way_taken(self, mover: Entity, x: float, y: float, robot) -> bool:
        if self._touches_robot(x, y, mover.radius_m, robot, self.visitor.personal_gap_m):
            # Keep clear of the robot, but stepping back from it is always allowed.
            if math.hypot(x - robot[0], y - robot[1]) < math.hypot(
                mover.x_m - robot[0], mover.y_m - robot[1]
            ):
                return True
        for other in self.entities:
            if other is mover or not other.active or other.phantom:
                continue
            gap = math.hypot(x - other.x_m, y - other.y_m) - mover.radius_m - other.radius_m
            if gap < 0.02:
                # Moving apart is always allowed, so two movers never lock each other.
                before = math.hypot(mover.x_m - other.x_m, mover.y_m - other.y_m)
                if math.hypot(x - other.x_m, y - other.y_m) < before:
                    return True
        return False

    def _advance(self, entity: Entity, tx: float, ty: float, dt_s: float, robot) -> str:
        """Move toward (tx, ty): "arrived", "moved" or "blocked"."""
        dx, dy = tx - entity.x_m, ty - entity.y_m
        dist = math.hypot(dx, dy)
        reach = entity.speed_m_s * dt_s
        if dist <= reach:
            nx, ny = tx, ty
        else:
            nx, ny = entity.x_m + dx / dist * reach, entity.y_m + dy / dist * reach
        if self._way_taken(entity, nx, ny, robot):
            return "blocked"
        entity.x_m, entity.y_m = nx, ny
        return "arrived" if dist <= reach else "moved"

    def _walk(self, entity: Entity, now_s: float, dt_s: float, robot) -> bool:
        self._make_room(entity, now_s, robot)
        if now_s < entity.dwell_until_s:
            return False
        if not entity.path:
            self._pick_target(entity, now_s)
            return False
        result = self._advance(entity, *entity.path[0], dt_s, robot)
        if result == "blocked":
            if entity.blocked_since_s < 0:
                entity.blocked_since_s = now_s
            elif now_s - entity.blocked_since_s > 3.0:
                entity.blocked_since_s = -1.0
                self._pick_target(entity, now_s)
            return False
        entity.blocked_since_s = -1.0
        if result == "arrived":
            dwell = self.visitor.dwell_s if entity.target_is_exhibit else 0.5
            entity.dwell_until_s = now_s + dwell * (0.5 + self.rng.random())
            entity.path = []
        return True

    def _make_room(self, entity: Entity, now_s: float, robot) -> None:
        """A visitor the robot has been next to for a while walks off, away from it."""
        gap = math.hypot(entity.x_m - robot[0], entity.y_m - robot[1]) - entity.radius_m - robot[2]
        if gap >= self.visitor.yield_gap_m:
            entity.near_robot_since_s = -1.0
            return
        if entity.near_robot_since_s < 0:
            entity.near_robot_since_s = now_s
        elif now_s - entity.near_robot_since_s >= self.visitor.patience_s:
            entity.near_robot_since_s = -1.0
            entity.dwell_until_s = now_s
            self._pick_target(entity, now_s, away_from=robot)

    def make_way(self, now_s: float, robot: tuple[float, float, float]) -> int:
        """The robot asked to pass: every visitor within `hear_m` of its rim stops what
        it is doing (a dwell at a case too) and walks off, away from it. How many did."""
        count = 0
        for entity in self.entities:
            if entity.kind != "visitor" or not entity.active:
                continue
            gap = math.hypot(entity.x_m - robot[0], entity.y_m - robot[1])
            if gap - entity.radius_m - robot[2] > self.visitor.hear_m:
                continue
            entity.near_robot_since_s = -1.0
            entity.dwell_until_s = now_s
            self._pick_target(entity, now_s, away_from=robot)
            if not entity.path:
                self._step_back(entity, robot)
            count += 1
        return count

    def _step_back(self, entity: Entity, robot) -> None:
        """A few steps straight away from the robot (or as near straight as is free)."""
        dx, dy = entity.x_m - robot[0], entity.y_m - robot[1]
        away = math.atan2(dy, dx)
        start = (entity.x_m, entity.y_m)
        for distance in (1.5, 1.0, 0.6):
            for turn in (0.0, 0.5, -0.5, 1.0, -1.0):
                a = away + turn
                spot = (start[0] + distance * math.cos(a), start[1] + distance * math.sin(a))
                if self.scene.clearance(*spot) >= entity.radius_m + 0.05 and self.scene.path_clear(
                    start, spot, entity.radius_m
                ):
                    entity.path = [spot]
                    entity.target_is_exhibit = False
                    return

    def _drive(self, entity: Entity, dt_s: float, robot) -> bool:
        if entity.path_index >= len(entity.path):
            return False
        result = self._advance(entity, *entity.path[entity.path_index], dt_s, robot)
        if result == "arrived":
            entity.path_index += 1
            if entity.path_index >= len(entity.path) and entity.loop:
                entity.path_index = 0
        return result != "blocked"

    # ----- sampling -------------------------------------------------------
    def _free_spot(self, radius_m, avoid, tries: int = 200):
        x0, y0, x1, y1 = self.scene.box
        for _ in range(tries):
            x = x0 + radius_m + self.rng.random() * max(0.0, x1 - x0 - 2 * radius_m)
            y = y0 + radius_m + self.rng.random() * max(0.0, y1 - y0 - 2 * radius_m)
            if self.scene.clearance(x, y) < radius_m + 0.05:
                continue
            if self._touches_robot(x, y, radius_m, avoid, 0.5):
                continue
            if any(math.hypot(x - e.x_m, y - e.y_m) < radius_m + e.radius_m for e in self.entities):
                continue
            return x, y
        return None

    def _exhibit_spot(self, radius_m: float):
        exhibits = self.scene.model.exhibits
        if not exhibits:
            return None
        points = exhibits[int(self.rng.integers(len(exhibits)))].points_m
        i = int(self.rng.integers(len(points)))
        (ax, ay), (bx, by) = points[i], points[(i + 1) % len(points)]
        # Anywhere along the side, at arm's length or a step back.
        t = 0.2 + 0.6 * self.rng.random()
        mx, my = ax + (bx - ax) * t, ay + (by - ay) * t
        length = math.hypot(bx - ax, by - ay)
        if length == 0:
            return None
        nx, ny = (by - ay) / length, -(bx - ax) / length
        standoff = radius_m + 0.2 + 0.4 * self.rng.random()
        for sign in (1.0, -1.0):  # the outward normal, whichever way the polygon turns
            x, y = mx + sign * nx * standoff, my + sign * ny * standoff
            if self.scene.clearance(x, y) >= radius_m + 0.05:
                return x, y
        return None

    def _pick_target(self, entity: Entity, now_s: float, *, away_from=None) -> None:
        """A new spot to walk to in a straight line (farther from `away_from`, if given)."""
        start = (entity.x_m, entity.y_m)
        for _ in range(10):
            exhibit = self.rng.random() < self.visitor.exhibit_bias
            spot = self._exhibit_spot(entity.radius_m) if exhibit else None
            if spot is None:
                exhibit = False
                spot = self._free_spot(entity.radius_m, (-1e9, -1e9, 0.0), tries=20)
            if spot is not None and away_from is not None:
                here = math.hypot(start[0] - away_from[0], start[1] - away_from[1])
                there = math.hypot(spot[0] - away_from[0], spot[1] - away_from[1])
                if there < here + 1.0:
                    continue
            if spot is not None and self.scene.path_clear(start, spot, entity.radius_m):
                entity.path = [spot]
                entity.target_is_exhibit = exhibit
                return
        entity.path = []
        entity.dwell_until_s = now_s + 1.0

    def _spawn_random(self, now_s: float, robot) -> None:
        mode = self.random_mode
        rx, ry, rr = robot
        vanish = now_s + mode.lifetime_s
        u = self.rng.random()
        if u < mode.inside_fraction:
            entity = Entity(self._new_id(), "random", rx, ry, 0.10, phantom=True)
            entity.vanish_s = vanish
            self.entities.append(entity)
            return
        if u < mode.inside_fraction + mode.surround_fraction:
            ring = rr + 0.35
            for k in range(6):
                angle = 2 * math.pi * k / 6
                entity = Entity(
                    self._new_id(),
                    "random",
                    rx + ring * math.cos(angle),
                    ry + ring * math.sin(angle),
                    0.15,
                )
                entity.vanish_s = vanish
                self.entities.append(entity)
            return
        for _ in range(5):
            radius = 0.1 + 0.2 * self.rng.random()
            gap = max(0.05, mode.min_gap_m)
            distance = rr + radius + gap + self.rng.random() * max(0.0, mode.range_m - radius)
            angle = 2 * math.pi * self.rng.random()
            x, y = rx + distance * math.cos(angle), ry + distance * math.sin(angle)
            if not self._touches_robot(x, y, radius, robot, 0.02):
                entity = Entity(self._new_id(), "random", x, y, radius)
                entity.vanish_s = vanish
                self.entities.append(entity)
                return

    # ----- views ----------------------------------------------------------
    def bodies(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (K, 2) and radii (K,) of active, solid entities."""
        solid = [e for e in self.entities if e.active and not e.phantom]
        centers = np.array([(e.x_m, e.y_m) for e in solid], dtype=float).reshape(-1, 2)
        radii = np.array([e.radius_m for e in solid], dtype=float)
        return centers, radii

    def phantoms(self) -> list[Entity]:
        return [e for e in self.entities if e.active and e.phantom]

    def active(self) -> list[Entity]:
        return [e for e in self.entities if e.active]

    @property
    def quiet(self) -> bool:
        """True when nothing can change by itself (no movers, timers or random mode)."""
        if self.random_mode.probability > 0:
            return False
        for e in self.entities:
            if e.kind in ("visitor", "cart"):
                return False
            if e.kind == "surprise" and (not e.active or e.vanish_s < math.inf):
                return False
        return True
