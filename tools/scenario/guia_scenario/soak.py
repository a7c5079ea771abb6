"""guia-soak: tours back to back until N simulated kilometres.

    just soak --km 20 [--maps museo,mapaEjemplo] [--visitors 5]
              [--random-obstacles P] [--speedup X] [--seed N]

One stack per shipped map, kept up for its share of the distance (the same
processes all along, so that their memory is what a day of touring leaves
them): a guide started again as soon as the last one finished, visitors
walking about and the seed's random obstacles appearing, the battery
draining and the brain going to charge when it must. Counted over the run:
collisions, interventions (a goal given up, a tour that did not complete, an
incident of severity error, a robot lost for 20 s whose pose the soak then
sets as a staff member would: each one a person has to see to), and each
service's resident memory (VmRSS) at the end of the first kilometre and at
the end. The last line is JSON: `km`, `collisions`, `interventions_per_km`,
`memory_growth_ratio` (the largest service's end over first-km memory, the
worst of the stacks) and the figures behind them.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from guia.brain.v1 import brain_pb2
from guia.common.v1 import common_pb2
from guia.localizer.v1 import localizer_pb2
from guia_launcher.main import open_router

from .manifest import REPO, Overrides, ScenarioError
from .observe import Observer
from .runner import ScenarioOptions, _free_port, bring_up, mesh_options, prepare
from .stack import Stack

# A guide that has not finished within this much sim time is stuck (an intervention).
TOUR_TIMEOUT_S = 1800.0
# A robot lost this long (sim s) waits for a person: the soak plays the staff member
# who sets its pose (an intervention), as the console would.
LOST_HELP_S = 20.0
LOST_MODES = (localizer_pb2.LOCALIZER_MODE_LOST, localizer_pb2.LOCALIZER_MODE_RELOCALIZING)


def rss_kib(pid: int) -> int | None:
    """Resident memory of `pid` (KiB), None when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def memory(stack: Stack) -> dict[str, int]:
    """Each running service's resident memory (KiB)."""
    out = {}
    for st in stack.launcher.status():
        pid = st["pid"]
        if isinstance(pid, int) and (kib := rss_kib(pid)) is not None:
            out[str(st["service"])] = kib
    return out


@dataclass
class MapSoak:
    world: str
    tours: int = 0
    completed: int = 0
    km: float = 0.0
    collisions: int = 0
    given_up: int = 0
    errors: list[str] = field(default_factory=list)
    interrupted: bool = False
    first_km_memory: dict[str, int] = field(default_factory=dict)
    end_memory: dict[str, int] = field(default_factory=dict)

    @property
    def interventions(self) -> int:
        return self.given_up + (self.tours - self.completed) + len(self.errors)

    def growth(self) -> tuple[float, str]:
        """(end over first-km memory, service) of the service that grew most."""
        worst = (1.0, "")
        for name, first in self.first_km_memory.items():
            end = self.end_memory.get(name)
            if end is not None and first > 0 and end / first > worst[0]:
                worst = (end / first, name)
        return worst


def help_the_lost_robot(obs: Observer) -> None:
    """What a staff member does for a lost robot: set its pose (the true one)."""
    here = obs.true_pose()
    if here is None:
        return
    pose = common_pb2.Pose2D(x_m=here[1], y_m=here[2], yaw_rad=obs.true_yaw, frame="map")
    obs.command(set_pose=brain_pb2.SetPose(pose=pose))


def soak_map(world: str, km: float, args: argparse.Namespace, log_dir: Path) -> MapSoak:
    d = REPO / "maps" / world
    options = ScenarioOptions(
        overrides=Overrides(
            map=str(d / "map.xml"),
            tour=str(d / "tour.xml"),
            sounds=str(d / "sounds.xml"),
            seed=args.seed,
            visitors=args.visitors,
            random_obstacles=args.random_obstacles,
            speedup=args.speedup,
            settings=[
                f"localizer.seed={args.seed}",
                f"base.random_obstacle_min_gap_m={args.random_obstacle_gap_m}",
            ],
        ),
        keep_logs=log_dir,
    )
    log_dir.mkdir(parents=True, exist_ok=True)
    manifest = prepare(options, log_dir)
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    robot_id = f"soak{uuid.uuid4().hex[:8]}"
    result = MapSoak(world)
    router = open_router(endpoint, lease_ms=1000)
    stack = Stack(manifest, robot_id=robot_id, endpoint=endpoint, log_dir=log_dir, restart=True)
    obs: Observer | None = None
    try:
        stack.start()
        obs = Observer(mesh_options(manifest, robot_id, endpoint))
        bring_up(stack, obs, manifest, options.startup_timeout_s, log_dir)
        clock = obs.node.clock
        seen_errors = 0
        lost_since: float | None = None
        try:
            while result.km < km:
                ack = obs.start_guide()
                if not ack.accepted:
                    raise ScenarioError(f"the brain refused start_guide: {ack.reason}")
                result.tours += 1
                t0 = clock.now()
                # The new guide's state first (the last one's said finished), then its end.
                with obs.lock:
                    obs.lock.wait_for(
                        lambda: obs.state is not None and not obs.state.tour_finished, timeout=10.0
                    )
                while True:
                    with obs.lock:
                        state = obs.state
                        stats = obs.stats
                    if state is not None and state.tour_finished:
                        break
                    if clock.now() - t0 > TOUR_TIMEOUT_S:
                        result.errors.append(
                            f"tour {result.tours}: not finished in {TOUR_TIMEOUT_S} s"
                        )
                        obs.command(stop=brain_pb2.StopAll(reason="soak: tour stuck"))
                        break
                    crashed = stack.crashed()
                    if crashed:
                        raise ScenarioError("a service keeps crashing:\n" + "\n".join(crashed))
                    now = clock.now()
                    lost = state is not None and state.localization in LOST_MODES
                    lost_since = (lost_since or now) if lost else None
                    if lost_since is not None and now - lost_since > LOST_HELP_S:
                        result.errors.append(f"{now:.0f} s lost for {LOST_HELP_S:.0f} s: pose set")
                        help_the_lost_robot(obs)
                        lost_since = None
                    km_now = (stats.distance_m if stats is not None else 0.0) / 1000
                    if not result.first_km_memory and km_now >= 1.0:
                        result.first_km_memory = memory(stack)
                    time.sleep(0.2)
                with obs.lock:
                    state, stats = obs.state, obs.stats
                    errors = obs.errors[seen_errors:]
                    seen_errors = len(obs.errors)
                if state is not None:
                    result.completed += int(state.tour_completed)
                    result.given_up += sum(1 for g in state.goals if g.status == "unreachable")
                if stats is not None:
                    result.km = stats.distance_m / 1000
                    result.collisions = int(stats.collisions)
                result.errors += [f"{t:.0f} s {kind}: {detail}" for t, kind, detail in errors]
                done = (
                    "completed" if state is not None and state.tour_completed else "NOT completed"
                )
                print(
                    f"  {world}: tour {result.tours} {done}, {result.km:.2f} of {km:.2f} km,"
                    f" {result.collisions} collisions, {result.interventions} interventions",
                    flush=True,
                )
        except KeyboardInterrupt:  # Ctrl-C (or SIGTERM): the figures so far
            result.interrupted = True
            print(f"  {world}: interrupted at {result.km:.2f} km", flush=True)
        result.end_memory = memory(stack)
        if not result.first_km_memory:
            result.first_km_memory = dict(result.end_memory)
    finally:
        stack.stop()
        if obs is not None:
            obs.close()
        router.close()
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="guia-soak", description=__doc__)
    p.add_argument("--km", type=float, default=20.0, help="simulated kilometres (default 20)")
    p.add_argument("--maps", default="museo,mapaEjemplo", help="shipped maps, in turn")
    p.add_argument("--visitors", type=int, default=5)
    p.add_argument(
        "--random-obstacles",
        type=float,
        default=0.02,
        help="the seed's random obstacles: chance per period (default 0.02)",
    )
    p.add_argument(
        "--random-obstacle-gap-m",
        type=float,
        default=0.5,
        help="they appear at least this far from the robot's rim (default 0.5; the seed's 0.05"
        " puts one where no base can brake)",
    )
    p.add_argument("--speedup", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--logs", type=Path, help="service logs here (default: a temp dir)")
    args = p.parse_args(argv)
    if not args.km > 0:
        p.error("--km must be > 0")
    worlds = [w.strip() for w in args.maps.split(",") if w.strip()]
    missing = [w for w in worlds if not (REPO / "maps" / w / "map.xml").is_file()]
    if missing:
        p.error(f"--maps: no maps/{'/, maps/'.join(missing)}/map.xml")
    logs = args.logs or Path(tempfile.mkdtemp(prefix="guia-soak-"))
    share = args.km / len(worlds)
    start = time.monotonic()
    results: list[MapSoak] = []
    # Ctrl-C and SIGTERM end the soak with the figures so far (a background job's
    # SIGINT may have been set to be ignored: take it back).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    for world in worlds:
        print(f"soak: {world}, {share:.2f} km (logs in {logs / world})", flush=True)
        try:
            results.append(soak_map(world, share, args, logs / world))
        except ScenarioError as err:
            print(f"guia-soak: {world}: {err}", file=sys.stderr)
            return 2
        if results[-1].interrupted:
            break
    km = sum(r.km for r in results)
    collisions = sum(r.collisions for r in results)
    interventions = sum(r.interventions for r in results)
    growth, grower = max((r.growth() for r in results), default=(1.0, ""))
    print()
    print("| map | km | tours | completed | collisions | interventions | most grown (end/1st km) |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        g, who = r.growth()
        print(
            f"| {r.world} | {r.km:.2f} | {r.tours} | {r.completed} | {r.collisions}"
            f" | {r.interventions} | {who or '-'} {g:.3f} |"
        )
        for e in r.errors:
            print(f"  {r.world}: {e}")
    print(f"wall time {time.monotonic() - start:.0f} s")
    figures = {
        "km": round(km, 3),
        "interrupted": any(r.interrupted for r in results),
        "collisions": collisions,
        "interventions": interventions,
        "interventions_per_km": round(interventions / km, 3) if km > 0 else None,
        "memory_growth_ratio": round(growth, 3),
        "memory_growth_service": grower,
        "memory_kib": {
            r.world: {"first_km": r.first_km_memory, "end": r.end_memory} for r in results
        },
    }
    print(json.dumps(figures))
    return 0 if collisions == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
