"""proto/KEYS.md is what the services declare: publishers, subscribers, queryables, queries.

Each service starts as its real binary with `GUIA_DECLARED_KEYS` set (both
mesh libraries then write what the node declared, once ready and at close),
is nudged down the paths where it queries (a plan, a goal, a guide), stops,
and its list is compared with the rows of KEYS.md that name it (or the copy
`GUIA_KEYS_MD` names). Any drift fails with one line per difference. `proto/keys.py` parses
the table (the one source of truth) and writes the key constants of both
mesh libraries; `test_constants_are_the_table` keeps them in step.

Rules of the comparison (what a row's cells mean):
- a party's parenthesised note is a comment (`simulator (sim only)`);
- `every service` means each service below; the `clock` row's subscribers
  (`--clock sim`) are not compared, the services here run on the wall clock;
- the console runs as `status`, `send` and `volume`; the scenario runner's observer
  runs in this process; parties not run here (`tests`, `any`,
  `emulated_pic`, the launcher) are documented only;
- `LAZY` lists the queries still trusted rather than observed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from guia.brain.v1.brain_pb2 import Command, StartGuide
from guia.common.v1.common_pb2 import Point2
from guia.map.v1.map_pb2 import (
    ObstaclesReply,
    ObstaclesRequest,
    SafetyRequest,
    SafetyState,
    TourReply,
    TourRequest,
)
from guia.nav.v1.nav_pb2 import PLAN_STATUS_NO_PATH, NavGoal, PlanRequest, PlanResult
from guia.timer.v1.timer_pb2 import TimerRequest
from guia_mesh import DECLARED_KEYS_ENV, STREAM, MeshError, Node, keys
from guia_testing.messages import localized
from guia_testing.paths import REPO, resolve_command

sys.path.insert(0, str(REPO / "proto"))
import keys as keytable  # noqa: E402  (proto/keys.py)

PLANTA3 = "maps/planta3/map.xml"
#: The table compared with the services (another copy to see a drift fail).
TABLE = Path(os.environ.get("GUIA_KEYS_MD", str(keytable.KEYS_MD)))


def _drive_timer(probe) -> None:  # type: ignore[no-untyped-def]
    # The timer declares a reply key's publisher at the first request for it.
    probe.publish(
        "timer/request",
        TimerRequest(
            timer_id="k", requester="brain", period_s=60.0, count=1, reply_key="brain/alarm"
        ),
    )


def _drive_global_planner(probe) -> None:  # type: ignore[no-untyped-def]
    # A plan asks map/inflated (no map here: the planner answers MAP_UNAVAILABLE).
    request = PlanRequest(request_id=1, start=Point2(x_m=1.0, y_m=1.0), goal=Point2(x_m=2.0))
    probe.query_until(keys.GLOBAL_PLANNER_PLAN, request, PlanResult, timeout_s=10.0)


def _drive_brain(probe) -> None:  # type: ignore[no-untyped-def]
    # A guide: the tour (one goal), a plan with no path, so a safety reduction.
    asked: list[str] = []

    def tour(_req):  # type: ignore[no-untyped-def]
        asked.append(keys.MAP_TOUR)
        reply = TourReply()
        goal = reply.tour.goals.add(id="far", kind="vitrina")
        goal.position.x_m = 3.0
        return reply

    def plan(req):  # type: ignore[no-untyped-def]
        asked.append(keys.GLOBAL_PLANNER_PLAN)
        res = PlanResult(request_id=req.request_id, status=PLAN_STATUS_NO_PATH)
        res.error.code, res.error.reason = 201, "no path"
        return res

    def safety(_req):  # type: ignore[no-untyped-def]
        asked.append(keys.MAP_SAFETY)
        return SafetyState(global_safety_m=0.3)

    probe.queryable(keys.MAP_TOUR, TourRequest, TourReply, tour)
    probe.queryable(keys.GLOBAL_PLANNER_PLAN, PlanRequest, PlanResult, plan)
    probe.queryable(keys.MAP_SAFETY, SafetyRequest, SafetyState, safety)
    probe.publish(keys.LOCALIZER_POSE, localized(0.0, 0.0), qos=STREAM)
    time.sleep(0.2)
    command = Command(console_id="keys", seq=1, start_guide=StartGuide())
    probe.publish(keys.BRAIN_COMMAND, command)
    deadline = time.monotonic() + 10.0
    while keys.MAP_SAFETY not in asked and time.monotonic() < deadline:
        time.sleep(0.05)


def _drive_local_planner(probe) -> None:  # type: ignore[no-untyped-def]
    # A goal with the sensors on: the planner asks map/grid for its window.
    probe.publish(keys.LOCALIZER_POSE, localized(1.0, 1.0), qos=STREAM)
    time.sleep(0.2)
    goal = NavGoal(goal_id=1, goal=Point2(x_m=3.0, y_m=1.0), use_sensors=True)
    probe.publish(keys.LOCAL_PLANNER_GOAL, goal)
    probe.publish(keys.LOCALIZER_POSE, localized(1.0, 1.0), qos=STREAM)
    time.sleep(0.5)


def _serve_map(probe) -> None:  # type: ignore[no-untyped-def]
    # The localizer comes up once it has the map's obstacles: an empty 4 x 3 m room.
    def obstacles(_req):  # type: ignore[no-untyped-def]
        reply = ObstaclesReply()
        reply.info.width_m, reply.info.height_m, reply.info.wall_m = 4.0, 3.0, 0.1
        return reply

    probe.queryable(keys.MAP_OBSTACLES, ObstaclesRequest, ObstaclesReply, obstacles)


# KEYS.md's name -> (command, params, alive name, a nudge down a lazy path)
SERVICES: dict[str, tuple[str, list[str], str | None, Callable[..., None] | None]] = {
    "map": ("guia-map", [f"--map={PLANTA3}", "--tour=maps/planta3/tour.xml"], None, None),
    "global_planner": ("guia-global-planner", ["--map-timeout-s=0.3"], None, _drive_global_planner),
    "local_planner": ("guia-local-planner", [], None, _drive_local_planner),
    "brain": ("guia-brain", [], None, _drive_brain),
    "timer": ("guia-timer", [], None, _drive_timer),
    "sound": ("guia-sound", ["--sounds=maps/planta3/sounds.xml", "--output=null"], None, None),
    "simulator": (
        "guia-sim",
        [f"--map={PLANTA3}", "--start-x-m=0.4", "--start-y-m=1.0"],
        None,
        None,
    ),
    "pic_bridge": ("guia-pic-bridge", ["--port=/nonexistent/guia-keys-tty"], "pic_bridge", None),
    "viewer": ("guia-viewer", ["--record={tmp}/viewer.rrd"], None, None),
    "localizer": ("guia-localizer", [], None, None),
}
#: What a service needs on the mesh before it comes up at all.
BEFORE: dict[str, Callable[..., None]] = {"localizer": _serve_map}
# Tools run once and exit: the subcommands, each with its flags.
TOOLS: dict[str, list[list[str]]] = {
    "console": [
        ["status", "--json", "--wait-s=1.0"],
        ["send", "--ack-timeout-s=0.5", "guide"],
        ["--timeout-s=0.5", "volume", "0.5"],
    ],
}

#: Queries a service makes only on some code path (a tour, a goal, a plan) and
#: does not yet declare up front (`Node.asks` in Python, `Node::asks` in Rust).
#: Each entry is trusted, not observed: remove it once the service calls `asks`.
LAZY: dict[str, set[str]] = {}

EVERY = "every service"
NOT_COMPARED = {("clock", "subscriber")}

Role = tuple[str, str, str]  # (service, role, key); role: publishes|subscribes|serves|asks


def expected(table: keytable.Table, services: set[str]) -> dict[Role, str]:
    """(service, role, key) -> message (a query's: 'Request -> Reply') from the table."""
    out: dict[Role, str] = {}

    def add(parties: tuple[str, ...], role: str, key: str, message: str) -> None:
        for party in parties:
            for name in services if party == EVERY else [party]:
                if name in services:
                    out[(name, role, key)] = message

    for p in table.publications:
        add(p.publishers, "publishes", p.key, p.message)
        if (p.key, "subscriber") not in NOT_COMPARED:
            add(p.subscribers, "subscribes", p.key, p.message)
    for q in table.queryables:
        add(q.served_by, "serves", q.key, f"{q.request} -> {q.reply}")
        add(q.asked_by, "asks", q.key, f"{q.request} -> {q.reply}")
    return out


_ROLE = {
    "publisher": "publishes",
    "subscriber": "subscribes",
    "queryable": "serves",
    "query": "asks",
}


def _short(full: str) -> str:
    return full.removeprefix("guia.")


def observed(declared: dict[str, list[dict[str, str]]]) -> dict[Role, str]:
    """The same shape from what each service wrote (liveliness tokens checked apart)."""
    out: dict[Role, str] = {}
    for name, entries in declared.items():
        for d in entries:
            role = _ROLE.get(d["kind"])
            if role is None or (d["key"], d["kind"]) in NOT_COMPARED:
                continue
            message = _short(d["type"])
            if role in ("serves", "asks"):
                message += f" -> {_short(d['reply'])}"
            out[(name, role, d["key"])] = message
    return out


def compare(table: keytable.Table, declared: dict[str, list[dict[str, str]]]) -> list[str]:
    """One line per drift between the table and what the services declared."""
    services = set(declared)
    want, got = expected(table, services), observed(declared)
    for name, lazy in LAZY.items():
        for key in lazy:
            role = (name, "asks", key)
            if name in services and role in want and role not in got:
                got[role] = want[role]  # trusted until declared up front
    lines = []
    for role in sorted(set(want) | set(got)):
        name, verb, key = role
        if role not in got:
            lines.append(f"- {name} {verb} {key} ({want[role]}): in KEYS.md, not declared")
        elif role not in want:
            lines.append(f"+ {name} {verb} {key} ({got[role]}): declared, not in KEYS.md")
        elif want[role] != got[role]:
            lines.append(f"~ {name} {verb} {key}: KEYS.md says {want[role]}, declared {got[role]}")
    for name, entries in sorted(declared.items()):
        tokens = [d["key"] for d in entries if d["kind"] == "liveliness"]
        if tokens and tokens != [f"{keytable.ALIVE}/{name}"]:
            lines.append(f"~ {name} declares the tokens {tokens}, expected alive/{name}")
    return lines


def read_declared(out_dir: Path) -> list[dict[str, str]]:
    entries: list[dict[str, str]] = []
    for path in sorted(out_dir.glob("*.json")):
        for d in json.loads(path.read_text())["declared"]:
            if d not in entries:
                entries.append(d)
    return entries


# -- the real services ---------------------------------------------------------


@pytest.mark.parametrize("name", list(SERVICES))
def test_service_declares(name, service, probe, tmp_path):
    command, params, alive, nudge = SERVICES[name]
    out = tmp_path / "declared"
    out.mkdir()
    params = [p.format(tmp=tmp_path) for p in params]
    if name in BEFORE:
        BEFORE[name](probe)
    svc = service(command, *params, alive_name=alive, env={DECLARED_KEYS_ENV: str(out)})
    if nudge is not None:
        nudge(probe)
    time.sleep(1.0)  # what it asks as it comes up (the viewer's map, the bridge's port)
    svc.stop()
    entries = read_declared(out)
    assert entries, f"{command} wrote no declared keys to {out}:\n{svc.log_text()[-2000:]}"
    drift = compare(keytable.load(TABLE), {name: entries})
    assert not drift, f"{name} and proto/KEYS.md differ:\n" + "\n".join(drift)


@pytest.mark.parametrize("name", list(TOOLS))
def test_tool_declares(name, mesh, tmp_path):
    out = tmp_path / "declared"
    out.mkdir()
    env = {**os.environ, DECLARED_KEYS_ENV: str(out)}
    for flags in TOOLS[name]:
        subprocess.run(
            [resolve_command(f"guia-{name}"), *mesh.args(), *flags],
            cwd=REPO, env=env, capture_output=True, timeout=30, check=False,
        )  # fmt: skip
    entries = read_declared(out)
    assert entries, f"guia-{name} wrote no declared keys"
    drift = compare(keytable.load(TABLE), {name: entries})
    assert not drift, f"{name} and proto/KEYS.md differ:\n" + "\n".join(drift)


def test_scenario_runner_declares(mesh, tmp_path):
    """The scenario runner's observer and its localization trace (in this process:
    the runner is a whole stack)."""
    from guia_scenario.observe import Observer
    from guia_scenario.trace import LocalizationTrace

    observer = Observer(mesh.options(), narrator=object())  # type: ignore[arg-type]
    try:
        LocalizationTrace(observer.node, tmp_path / "trace.jsonl", 0.2)
        entries = [vars(d) for d in observer.node.declared]
    finally:
        observer.node.close()
    drift = compare(keytable.load(TABLE), {"scenario runner": entries})
    assert not drift, "the scenario runner and proto/KEYS.md differ:\n" + "\n".join(drift)


def test_a_node_writes_what_it_declared_and_asked_at_close(mesh, tmp_path, monkeypatch):
    monkeypatch.setenv(DECLARED_KEYS_ENV, str(tmp_path))
    node = Node("keys_probe", mesh.options())
    node.asks(keys.MAP_TOUR, TourRequest, TourReply)  # up front: nothing on the wire
    node.ready()
    first = read_declared(tmp_path)  # written once ready
    with pytest.raises(MeshError):
        node.query(keys.GLOBAL_PLANNER_PLAN, PlanRequest(), PlanResult, timeout_s=0.2)
    node.close()
    last = read_declared(tmp_path)
    plan = {"kind": "query", "key": "global_planner/plan", "type": "guia.nav.v1.PlanRequest",
            "reply": "guia.nav.v1.PlanResult"}  # fmt: skip
    tour = {"kind": "query", "key": "map/tour", "type": "guia.map.v1.TourRequest",
            "reply": "guia.map.v1.TourReply"}  # fmt: skip
    token = {"kind": "liveliness", "key": "alive/keys_probe", "type": "", "reply": ""}
    assert tour in first and token in first and plan not in first
    assert plan in last and tour in last
    assert {"kind": "publisher", "key": "incidents", "type": "guia.common.v1.Incident",
            "reply": ""} in last  # fmt: skip


# -- the table itself ------------------------------------------------------------


def test_constants_are_the_table():
    stale = keytable.stale()
    assert not stale, (
        f"{[str(p) for p in stale]} differ from proto/KEYS.md: run python proto/keys.py"
    )


def _consistent(table: keytable.Table) -> dict[str, list[dict[str, str]]]:
    """What services that follow `table` exactly would declare."""
    declared: dict[str, list[dict[str, str]]] = {}
    names = {*SERVICES, *TOOLS, "scenario runner"}
    for (name, role, key), message in expected(table, names).items():
        kind = {v: k for k, v in _ROLE.items()}[role]
        request, _, reply = message.partition(" -> ")
        declared.setdefault(name, []).append(
            {
                "kind": kind,
                "key": key,
                "type": f"guia.{request}",
                "reply": reply and f"guia.{reply}",
            }
        )
    return declared


def test_a_planted_drift_fails(tmp_path):
    """A KEYS.md row changed in a copy: the comparison names the drift, line by line."""
    real = keytable.load()
    declared = _consistent(real)
    assert compare(real, declared) == []
    text = keytable.KEYS_MD.read_text()
    row = (
        "| `map/changed` | map.v1.MapChanged | event | map"
        " | global_planner, local_planner, localizer, viewer |"
    )
    assert row in text
    planted = text.replace(
        row, row.replace("| map |", "| brain |").replace("MapChanged", "MapInfo")
    )
    copy = tmp_path / "KEYS.md"
    copy.write_text(planted)
    drift = compare(keytable.load(copy), declared)
    print("\n".join(drift))
    assert "- brain publishes map/changed (map.v1.MapInfo): in KEYS.md, not declared" in drift
    assert "+ map publishes map/changed (map.v1.MapChanged): declared, not in KEYS.md" in drift
    assert (
        "~ viewer subscribes map/changed: KEYS.md says map.v1.MapInfo, declared map.v1.MapChanged"
        in drift
    )
