"""One scenario run: an isolated mesh, deploy/sim headless with the run's
overrides, the guide started like a console would, the end awaited, a report."""

from __future__ import annotations

import math
import random
import socket
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from guia.map.v1 import map_pb2
from guia_launcher.main import open_router
from guia_mesh import MeshOptions, keys

from .chaos import Chaos
from .manifest import (
    REPO,
    ROBOT_MANIFEST,
    Overrides,
    ScenarioError,
    apply_overrides,
    first_goal_pose,
    load_manifest,
)
from .narrate import Narrator
from .observe import Observer
from .report import build_report
from .stack import Stack
from .trace import LocalizationTrace, map_header

# The services a run waits for (liveliness names) when the manifest has them.
_ALIVE = {
    "map": "map",
    "global_planner": "global_planner",
    "local_planner": "local_planner",
    "brain": "brain",
    "timer": "timer",
    "sound": "sound",
    "simulator": "simulator",
    "viewer": "viewer",
    "pic_bridge": "pic_bridge",
    "emulated_pic": "emulated_pic",
    "localizer": "localizer",
}


@dataclass
class ScenarioOptions:
    overrides: Overrides = field(default_factory=Overrides)
    timeout_s: float = 600.0  # sim seconds
    # Take control (user mode) this many sim seconds after the guide started.
    takeover_after_s: float | None = None
    startup_timeout_s: float = 90.0  # wall seconds
    keep_logs: Path | None = None
    # "simulator" (deploy/sim.toml as it is) or "emulated-pic": the PIC bridge
    # and an emulated PIC on a pty, standing on the simulator's world.
    base: str = "simulator"
    # Line faults of the emulated PIC: fraction of bytes corrupted, dropped.
    line_faults: tuple[float, float] = (0.05, 0.02)
    # Tells the run as it goes (events, a progress line); None: silent.
    narrator: Narrator | None = None
    # The kidnapped robot: once it has stood at the tour's goal of this index
    # (0-based) for KIDNAP_SETTLED_S, during the goal's action, it is carried
    # `kidnap_m` away (a seeded direction, to free space).
    kidnap_after_goal: int | None = None
    kidnap_m: float = 5.0
    kidnap_seed: int = 1
    # Write what the localizer sees (odometry, scans, truth) here (trace.py).
    trace_localization: Path | None = None
    # Chaos (chaos.py): SIGKILL this service (its manifest name: map, brain, base, ...)
    # once while the robot drives, at a moment drawn from `kill_seed`; restarts on.
    kill: str | None = None
    kill_seed: int = 1


@dataclass
class ScenarioResult:
    report: dict[str, Any]
    log_dir: Path
    takeover: Takeover | None = None
    error: str = ""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def prepare(options: ScenarioOptions, run_dir: Path) -> dict[str, Any]:
    """The run's manifest (deploy/sim.toml with overrides and the default start);
    `run_dir` holds what the run makes (the pty pair of an emulated PIC)."""
    o = options.overrides
    base = load_manifest()
    params = base["services"]
    map_path = o.map or params["map"]["params"]["map"]
    tour_path = o.tour or params["map"]["params"]["tour"]
    for label, path in (("--map", map_path), ("--tour", tour_path), ("--sounds", o.sounds)):
        if path and not (Path(path) if Path(path).is_absolute() else REPO / path).is_file():
            raise ScenarioError(f"{label}: no such file: {path}")
    if o.start is None:
        o.start = first_goal_pose(map_path, tour_path)
    o.map, o.tour = map_path, tour_path
    manifest = apply_overrides(base, o)
    if options.base == "emulated-pic":
        from .parity import emulated_pic_manifest

        corrupt, drop = options.line_faults
        robot = load_manifest(ROBOT_MANIFEST)["services"]["base"]
        manifest = emulated_pic_manifest(
            manifest, run_dir=run_dir, bridge=robot["params"], corrupt=corrupt, drop=drop
        )
    elif options.base != "simulator":
        raise ScenarioError(f"--base: {options.base!r} is neither simulator nor emulated-pic")
    return manifest


@dataclass
class Takeover:
    """How the robot stopped after the user took control (sim seconds from the command)."""

    speed_m_s: float  # true speed when the command was sent
    react_s: float | None  # until the true speed started to fall
    stop_s: float | None  # until it stayed under 1 cm/s


def measure_takeover(intervals: list[tuple[float, float, float]], t_cmd: float) -> Takeover:
    """From (start, end, mean true speed) intervals around a takeover at `t_cmd`.

    Both figures are upper bounds at the pose period's resolution: the
    reaction ends with the first interval whose speed fell, the stop starts
    with the first interval of the still tail.
    """
    before = [v for ta, tb, v in intervals if tb <= t_cmd + 1e-9]
    v0 = before[-1] if before else 0.0
    after = [(ta, tb, v) for ta, tb, v in intervals if tb > t_cmd + 1e-9]
    react = next((tb - t_cmd for _, tb, v in after if v < v0 - 0.02 or v < 0.01), None)
    stop = None
    for i, (ta, _, v) in enumerate(after):
        if v < 0.01 and all(s < 0.01 for _, _, s in after[i:]):
            stop = max(0.0, ta - t_cmd)
            break
    return Takeover(v0, react, stop)


def start_trace(obs: Observer, manifest: dict[str, Any], path: Path) -> LocalizationTrace:
    """The localization trace of this run, headed by the map the ring sees."""
    reply = obs.node.query(
        keys.MAP_OBSTACLES, map_pb2.ObstaclesRequest(), map_pb2.ObstaclesReply, timeout_s=5.0
    )
    here = obs.true_pose()
    params = manifest["services"]["base"]["params"]
    start = (float(params.get("start_x_m", 0.0)), float(params.get("start_y_m", 0.0)))
    initial = (start[0], start[1], float(params.get("start_yaw_rad", 0.0)))
    if here is not None:
        initial = (here[1], here[2], initial[2])
    trace = LocalizationTrace(obs.node, path, float(params.get("robot_radius_m", 0.2)))
    trace.start(map_header(reply, initial))
    return trace


# The kidnap comes this long after the robot arrived at its goal (it has
# stopped; the goal's action is under way), sim seconds.
KIDNAP_SETTLED_S = 0.5
# A kidnap puts the robot where its ring sees the map: within this of a wall
# or case (in the middle of an empty room a 2 m ring sees nothing, and
# nothing tells one such spot from another without moving or beacons)...
KIDNAP_SEEN_M = 1.5
# ...and clear of it by at least this (the simulator refuses an overlap).
KIDNAP_CLEAR_M = 0.45


def _segments(
    reply: map_pb2.ObstaclesReply, *, glass: bool
) -> list[tuple[float, float, float, float]]:
    """The walls' inner edges and the obstacles' edges (glass ones only with `glass`)."""
    w, h, band = reply.info.width_m, reply.info.height_m, reply.info.wall_m
    rings = [[(band, band), (w - band, band), (w - band, h - band), (band, h - band)]]
    rings += [
        [(p.x_m, p.y_m) for p in o.polygon.points] for o in reply.obstacles if glass or not o.glass
    ]
    out = []
    for ring in rings:
        for a, b in zip(ring, ring[1:] + ring[:1], strict=True):
            out.append((*a, *b))
    return out


def _clearance(x: float, y: float, segments: list[tuple[float, float, float, float]]) -> float:
    best = math.inf
    for ax, ay, bx, by in segments:
        dx, dy = bx - ax, by - ay
        t = ((x - ax) * dx + (y - ay) * dy) / max(dx * dx + dy * dy, 1e-12)
        t = min(1.0, max(0.0, t))
        best = min(best, math.hypot(x - ax - t * dx, y - ay - t * dy))
    return best


def kidnap(obs: Observer, options: ScenarioOptions) -> str:
    """Carry the robot `kidnap_m` away, in the first of 72 directions from a seeded
    one that ends in free space where the ring sees the map. "" when done."""
    here = obs.true_pose()
    if here is None:
        return "kidnap: no true pose yet"
    _, x, y = here
    reply = obs.node.query(
        keys.MAP_OBSTACLES, map_pb2.ObstaclesRequest(), map_pb2.ObstaclesReply, timeout_s=5.0
    )
    solid, seen = _segments(reply, glass=True), _segments(reply, glass=False)
    rng = random.Random(options.kidnap_seed)
    first = rng.uniform(0, 2 * math.pi)
    refusals = []
    for k in range(72):
        angle = first + k * 2 * math.pi / 72
        to = (x + options.kidnap_m * math.cos(angle), y + options.kidnap_m * math.sin(angle))
        if _clearance(*to, solid) < KIDNAP_CLEAR_M or _clearance(*to, seen) > KIDNAP_SEEN_M:
            continue
        why = obs.teleport(*to, rng.uniform(-math.pi, math.pi))
        if not why:
            with obs.lock:
                obs.observed.kidnap = (obs.node.clock.now(), (x, y), to)
            if options.narrator is not None:
                options.narrator.line(
                    f"kidnap: carried from ({x:.1f}, {y:.1f}) to ({to[0]:.1f}, {to[1]:.1f})"
                )
            return ""
        refusals.append(why)
    why = f" ({refusals[0]})" if refusals else ""
    return f"kidnap: no free place {options.kidnap_m} m away near a wall or case{why}"


def bring_up(
    stack: Stack, obs: Observer, manifest: dict[str, Any], startup_timeout_s: float, log_dir: Path
) -> None:
    """Wait until every service of the run is up, the clock runs and a fresh pose came."""
    wanted = {
        _ALIVE[svc.get("impl", name)]
        for name, svc in manifest["services"].items()
        if svc.get("impl", name) in _ALIVE
    }
    deadline = time.monotonic() + startup_timeout_s
    while not wanted <= obs.alive():
        crashed = stack.crashed()
        if crashed:
            raise ScenarioError("a service died at start:\n" + "\n".join(crashed))
        if time.monotonic() > deadline:
            missing = sorted(wanted - obs.alive())
            raise ScenarioError(
                f"services not up within {startup_timeout_s} s: {missing} (logs in {log_dir})"
            )
        time.sleep(0.2)
    if not obs.node.clock.wait_started(30.0):
        raise ScenarioError("no `clock` from the simulator within 30 s")
    # The brain needs a pose before a guide can start: wait for a localizer/pose that
    # came 0.3 s of wall time after every service was up, so the brain's
    # subscription had surely reached the base (a still simulator sends its pose
    # once, then every idle_period_s of wall time; through the bridge it comes over
    # the line, after the ground truth). In sim seconds "a while" shrank with the
    # speedup, and at 10x the brain could miss the only pose for 2 s.
    up_wall = time.monotonic() + 0.3
    with obs.lock:
        if not obs.lock.wait_for(
            lambda: (
                bool(obs.true_poses)
                and obs.stats is not None
                and obs.pose_wall is not None
                and obs.pose_wall > up_wall
            ),
            timeout=30.0,
        ):
            raise ScenarioError(
                "no sim/true_pose, sim/stats or fresh localizer/pose within 30 s of the clock"
            )
    time.sleep(0.3)


def mesh_options(manifest: dict[str, Any], robot_id: str, endpoint: str) -> MeshOptions:
    """The run's own session (the observer's) on its router."""
    return MeshOptions(
        mode="peer",
        connect=[endpoint],
        listen=["tcp/127.0.0.1:0"],
        no_multicast_scouting=True,
        cfg=["transport/link/tx/lease:1000"],
        robot_id=robot_id,
        clock="sim" if manifest.get("clock") == "sim" else "wall",
    )


def run_scenario(options: ScenarioOptions) -> ScenarioResult:
    log_dir = options.keep_logs or Path(tempfile.mkdtemp(prefix="guia-scenario-"))
    log_dir.mkdir(parents=True, exist_ok=True)
    manifest = prepare(options, log_dir)
    # Whoever runs the world (the simulator, or the emulated PIC) sets the pace.
    world = manifest["services"].get("pic", manifest["services"]["base"])
    speedup = float(world["params"].get("speedup", 1.0))
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    robot_id = f"scn{uuid.uuid4().hex[:8]}"
    mesh = mesh_options(manifest, robot_id, endpoint)
    chaos: Chaos | None = None
    if options.kill is not None:
        svc = manifest["services"].get(options.kill)
        if svc is None:
            raise ScenarioError(
                f"--kill: no service {options.kill!r} in the run "
                f"(it has {', '.join(sorted(manifest['services']))})"
            )
        chaos = Chaos(
            options.kill,
            _ALIVE.get(svc.get("impl", options.kill), options.kill),
            seed=options.kill_seed,
            speedup=speedup,
            can_slow="pic" not in manifest["services"],
        )
    router = open_router(endpoint, lease_ms=1000)
    stack = Stack(
        manifest, robot_id=robot_id, endpoint=endpoint, log_dir=log_dir, restart=chaos is not None
    )
    wall0 = time.monotonic()
    # When the tour ended: the real-time factor counts the start-up, not the
    # shut-down nor the wait for the last sim/stats.
    wall_end: float | None = None
    obs: Observer | None = None
    trace: LocalizationTrace | None = None
    error = ""
    takeover: Takeover | None = None
    try:
        narrator = options.narrator
        if narrator is not None:
            narrator.line(f"starting {len(manifest['services'])} services (logs in {log_dir})")
        stack.start()
        obs = Observer(mesh, narrator)
        bring_up(stack, obs, manifest, options.startup_timeout_s, log_dir)
        clock = obs.node.clock
        if options.trace_localization is not None:
            trace = start_trace(obs, manifest, options.trace_localization)
        if narrator is not None:
            narrator.line(
                f"[{clock.now():7.1f} s] every service up after {time.monotonic() - wall0:.0f} s:"
                " starting the guide"
            )
        ack = obs.start_guide()
        if not ack.accepted:
            raise ScenarioError(f"the brain refused start_guide: {ack.reason}")
        t_start = clock.now()
        t_end = t_start + options.timeout_s
        wall_guard = time.monotonic() + options.timeout_s / max(speedup, 0.1) * 3 + 60
        took_over = False
        kidnapped = False
        t_done: float | None = None  # when the brain said the tour finished
        while True:
            now = clock.now()
            with obs.lock:
                state = obs.state
            if state is not None and state.tour_finished:
                # The report's distance and clearance from a sim/stats sent after the
                # end (the simulator republishes unchanged stats every idle_period_s).
                t_done = clock.now()
                wall_end = time.monotonic()
                obs.wait_stats_after(t_done, timeout_s=3.0)
                break
            if options.takeover_after_s is not None and not took_over:
                if now - t_start >= options.takeover_after_s:
                    t_cmd = clock.now()
                    obs.take_over()
                    took_over = True
                    clock.sleep(3.0)
                    takeover = measure_takeover(obs.speed_at(t_cmd), t_cmd)
                    break
            if options.kidnap_after_goal is not None and not kidnapped and state is not None:
                goals = state.goals
                k = options.kidnap_after_goal
                arrived = goals[k].arrived_s if k < len(goals) else 0.0
                if arrived and now >= arrived + KIDNAP_SETTLED_S:
                    kidnapped = True
                    error = kidnap(obs, options)
                    if error:
                        break
            if chaos is not None and chaos.phase != "done":
                chaos.poll(now, t_start, obs, stack)
                if chaos.error:
                    error = chaos.error
                    break
            if now > t_end:
                error = f"timeout: the tour did not end within {options.timeout_s} s of sim time"
                break
            if time.monotonic() > wall_guard:
                error = (
                    f"timeout: the tour did not end within {wall_guard - wall0:.0f} s of wall"
                    f" time ({now - t_start:.0f} s of sim time: the world ran slower than the"
                    " speedup asks)"
                )
                break
            if narrator is not None:
                with obs.lock:
                    distance_m = obs.stats.distance_m if obs.stats is not None else 0.0
                narrator.progress(sim_s=now - t_start, distance_m=distance_m)
            crashed = stack.crashed()
            if crashed:
                error = "a service died:\n" + "\n".join(crashed)
                break
            time.sleep(0.05)
        if chaos is not None and chaos.phase == "killed":
            chaos.finish(obs, stack, clock.now())  # the tour ended before the watch did
        observed = obs.snapshot()
        observed.sim_time_s = (clock.now() if t_done is None else t_done) - t_start
    except ScenarioError as err:
        error = str(err)
        observed = obs.snapshot() if obs is not None else None  # type: ignore[assignment]
    finally:
        if options.narrator is not None:
            options.narrator.end()
        stack.stop()
        if trace is not None:
            trace.close()
        if obs is not None:
            obs.close()
        router.close()
    if observed is None:
        from .report import Observed

        observed = Observed()
    observed.wall_time_s = (wall_end if wall_end is not None else time.monotonic()) - wall0
    if error:
        observed.completed = False
        observed.incidents.append((observed.sim_time_s, "scenario_error", error))
    if not math.isfinite(observed.min_clearance_m):
        observed.min_clearance_m = math.inf
    report = build_report(observed)
    if chaos is not None:
        report["chaos"] = (
            chaos.result.as_dict()
            if chaos.result is not None
            else {"service": chaos.service, "killed": chaos.phase not in ("waiting", "slowed")}
        )
    return ScenarioResult(report, log_dir, takeover, error)
