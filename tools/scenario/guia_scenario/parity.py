"""The sim manifest with the base behind the serial line: sim-to-real parity runs.

`emulated_pic_manifest(sim, bridge=...)` turns a `deploy/sim.toml`-style
manifest (its `[services.base]` the simulator) into one where `base` is the
PIC bridge (with `bridge`'s parameters: the runner passes deploy/robot.toml's,
so the robot's own bridge is what runs) and a new service `pic` is the
emulated PIC, standing on the same world
(every simulator parameter is passed on), making its own pty pair with
socat, damaging the line, and publishing the ground truth a scenario is
judged on (`--truth`). Nothing else in the manifest changes: the same map,
planners, brain, sounds. The simulator's `speedup` goes to the emulated PIC,
whose sim clock (the mesh's `clock`) the bridge follows: the serial line
keeps 115200 baud and its timeouts in sim seconds (services/emulated_pic).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any


def emulated_pic_manifest(
    sim: dict[str, Any],
    *,
    run_dir: Path,
    bridge: dict[str, Any] | None = None,
    corrupt: float = 0.05,
    drop: float = 0.02,
    fault_seed: int = 7,
) -> dict[str, Any]:
    manifest = copy.deepcopy(sim)
    services = manifest.get("services", {})
    base = services.get("base")
    if base is None or base.get("impl", "base") != "simulator":
        raise ValueError("the manifest's [services.base] is not the simulator (impl = 'simulator')")
    world = dict(base.get("params", {}))
    # The collision monitor runs in the bridge, before the line (the PIC only caps).
    safety = {k: world.pop(k) for k in list(world) if k.startswith("safety_")}
    if "robot_radius_m" in world:
        safety["robot_radius_m"] = world["robot_radius_m"]
    host_end, device_end = run_dir / "pic-host", run_dir / "pic-dev"
    services["base"] = {
        "host": base.get("host", "robot"),
        "impl": "pic_bridge",
        "params": {
            **safety,
            **(bridge or {}),
            "port": str(host_end),
            "sensor_range_m": world.get("sensor_range_m", 2.0),
            # The emulated PIC makes the pty once it is up (seconds on a loaded machine).
            "open_wait_s": 30.0,
        },
    }
    services["pic"] = {
        "host": base.get("host", "robot"),
        "impl": "emulated_pic",
        "params": {
            **world,
            "port": str(device_end),
            "socat_link": str(host_end),
            "truth": True,
            "corrupt": corrupt,
            "drop": drop,
            "fault_seed": fault_seed,
            "stats_file": str(run_dir / "pic-stats.json"),
        },
    }
    return manifest
