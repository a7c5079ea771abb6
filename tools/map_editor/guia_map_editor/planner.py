"""Reachability of the tour: ask the global planner's offline CLI, leg by leg.

``guia-plan --map M --from X,Y --to X,Y --radius R --safety S --max-replan N`` (metres)
prints one JSON object with a ``status``. The editor writes the map being edited to a
temp file, plans every goal on its own (does the robot fit there?) and every leg of the
tour (goal i-1 to goal i), and turns the answers into issues. If the binary is not
built, the answer says so and how to build it; nothing fails.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .checks import ERROR, WARNING, Issue
from .fileformats import write_map
from .model import MapDoc, Tour
from .storage import digest

BUILD_HINT = "build it with `cargo build --release -p guia-global-planner` (or `just build`)"
PLAN_TIMEOUT_S = 20.0


@dataclass(frozen=True)
class PlanSettings:
    radius_m: float = 0.20
    safety_m: float = 0.60
    max_replan: int = 3
    # Lowest safety a replan may reduce to; None leaves guia-plan's own default.
    min_safety_m: float | None = None


def repo_root() -> Path:
    """The checkout this package lives in (tools/map_editor/guia_map_editor -> root)."""
    return Path(__file__).resolve().parents[3]


def find_planner(root: Path | None = None) -> tuple[Path | None, str]:
    """The guia-plan binary to use, and where it was looked for (for the message)."""
    explicit = os.environ.get("GUIA_PLAN")
    if explicit:
        path = Path(explicit)
        return (path if path.is_file() else None), f"GUIA_PLAN={explicit}"
    root = root or repo_root()
    target = Path(os.environ.get("CARGO_TARGET_DIR") or root / "target")
    candidates = [target / "release" / "guia-plan", target / "debug" / "guia-plan"]
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return path, str(path)
    on_path = shutil.which("guia-plan")
    if on_path:
        return Path(on_path), on_path
    return None, " or ".join(str(p) for p in candidates) + " or PATH"


def _last_json_object(text: str) -> dict[str, Any] | None:
    for line in reversed(text.strip().splitlines()):
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            return value
    return None


class Reachability:
    """Plans legs with the CLI and remembers answers (same map bytes, same leg: same answer)."""

    def __init__(self, planner: Path | None, searched: str, *, cache_size: int = 1024):
        self.planner = planner
        self.searched = searched
        self._cache: OrderedDict[tuple[Any, ...], dict[str, Any]] = OrderedDict()
        self._cache_size = cache_size
        self._lock = threading.Lock()

    def _plan(
        self,
        map_file: Path,
        key_base: tuple[Any, ...],
        start: tuple[float, float],
        goal: tuple[float, float],
        settings: PlanSettings,
    ) -> dict[str, Any]:
        assert self.planner is not None
        key = (*key_base, start, goal, settings)
        with self._lock:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key]
        argv = [
            str(self.planner), "--map", str(map_file),
            "--from", f"{start[0]!r},{start[1]!r}", "--to", f"{goal[0]!r},{goal[1]!r}",
            "--radius", repr(settings.radius_m), "--safety", repr(settings.safety_m),
            "--max-replan", str(settings.max_replan),
        ]  # fmt: skip
        if settings.min_safety_m is not None:
            argv += ["--min-safety", repr(settings.min_safety_m)]
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=PLAN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return {"status": "planner_timeout", "reason": f"no answer in {PLAN_TIMEOUT_S:.0f} s"}
        except OSError as err:
            return {"status": "planner_failed", "reason": str(err)}
        answer = _last_json_object(done.stdout)
        stderr = done.stderr.strip().splitlines()
        if answer is None or "status" not in answer:
            reason = stderr[-1] if stderr else f"exit code {done.returncode}, no JSON on stdout"
            return {"status": "planner_failed", "reason": reason}
        if answer.get("status") != "ok" and not _reason(answer) and stderr:
            # guia-plan explains a refusal on stderr ("start_blocked: start (x, y) is ...").
            answer = {**answer, "reason": stderr[-1].split(": ", 1)[-1]}
        with self._lock:
            self._cache[key] = answer
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return answer

    def check(self, doc: MapDoc, tour: Tour | None, settings: PlanSettings) -> dict[str, Any]:
        """Plan every leg; returns ``{available, message, legs, issues}`` for the browser."""
        if self.planner is None:
            return {
                "available": False,
                "message": f"reachability not checked: the global planner's CLI guia-plan "
                f"was not found ({self.searched}); {BUILD_HINT}",
                "legs": [],
                "issues": [],
            }
        goals = tour.goals if tour else []
        if not goals:
            return {
                "available": True,
                "message": "no tour goals to check",
                "legs": [],
                "issues": [],
            }
        data = write_map(doc)
        scale = doc.units_per_m()
        planner_stat = self.planner.stat()
        key_base = (digest(data), str(self.planner), planner_stat.st_mtime_ns)
        legs: list[dict[str, Any]] = []
        # One issue per goal and kind, in order of discovery: a blocked goal blocks every
        # leg that touches it; of two safety reductions the deeper one is the news.
        found: dict[tuple[str, int | None], tuple[int, Issue]] = {}
        with tempfile.TemporaryDirectory(prefix="guia-map-editor-") as tmp:
            map_file = Path(tmp) / "map.xml"
            map_file.write_bytes(data)
            # Each goal alone first (does the robot fit there?), then each leg.
            n = len(goals)
            pairs = [(i, i) for i in range(n)] + [(i - 1, i) for i in range(1, n)]
            for a, b in pairs:
                start = (goals[a].x / scale, goals[a].y / scale)
                goal = (goals[b].x / scale, goals[b].y / scale)
                answer = self._plan(map_file, key_base, start, goal, settings)
                leg = _leg(answer, a, b, scale)
                legs.append(leg)
                replans = int(leg["replans"] or 0)
                for issue in _leg_issues(leg, goals[a].id, goals[b].id, settings):
                    key = (issue.code, issue.index)
                    if key not in found or (
                        issue.code == "reduced_safety" and replans > found[key][0]
                    ):
                        found[key] = (replans, issue)
        issues = [issue for _, issue in found.values()]
        blocked = sum(1 for leg in legs if leg["from"] == leg["to"] and leg["status"] != "ok")
        bad = sum(1 for leg in legs if leg["from"] != leg["to"] and leg["status"] != "ok")
        message = (
            f"all {n} goals and {n - 1} legs reachable"
            if blocked == bad == 0
            else f"{blocked} of {n} goals blocked, {bad} of {n - 1} legs not reachable"
        )
        return {
            "available": True,
            "message": f"{message} (planner {self.planner.name}, radius {settings.radius_m} m, "
            f"safety {settings.safety_m} m, max {settings.max_replan} replans"
            + ("" if settings.min_safety_m is None else f" down to {settings.min_safety_m} m")
            + ")",
            "legs": legs,
            "issues": [i.to_json() for i in issues],
        }


def _leg(answer: dict[str, Any], a: int, b: int, scale: float) -> dict[str, Any]:
    path = answer.get("path") or []
    try:
        path_units = [[float(x) * scale, float(y) * scale] for x, y in path]
    except (TypeError, ValueError):
        path_units = []
    return {
        "from": a,
        "to": b,
        "status": str(answer.get("status")),
        "path": path_units,
        "safety_m": answer.get("safety_m"),
        "replans": answer.get("replans"),
        "cost_m": answer.get("cost_m"),
        "reason": _reason(answer),
    }


def _reason(answer: dict[str, Any]) -> str:
    return str(answer.get("reason") or answer.get("error") or answer.get("message") or "")


def _leg_issues(
    leg: dict[str, Any], from_id: str, to_id: str, settings: PlanSettings
) -> list[Issue]:
    status, a, b = leg["status"], leg["from"], leg["to"]
    reason = f": {leg['reason']}" if leg["reason"] else ""
    label = (
        f"goal {a + 1} '{from_id}'" if a == b else f"leg {a + 1} '{from_id}' -> {b + 1} '{to_id}'"
    )
    if status == "ok":
        replans = leg["replans"] or 0
        if replans and isinstance(leg["safety_m"], int | float):
            return [
                Issue(
                    WARNING,
                    "reduced_safety",
                    f"{label}: reachable only with the safety distance reduced to "
                    f"{leg['safety_m']:.2f} m ({replans} replans)",
                    "goal",
                    b,
                )
            ]
        return []
    if status == "start_blocked":
        return [
            Issue(
                ERROR,
                "goal_blocked",
                f"goal {a + 1} '{from_id}': the robot does not fit "
                f"there (radius {settings.radius_m} m){reason}",
                "goal",
                a,
            )
        ]
    if status == "goal_blocked":
        return [
            Issue(
                ERROR,
                "goal_blocked",
                f"goal {b + 1} '{to_id}': the robot does not fit "
                f"there (radius {settings.radius_m} m){reason}",
                "goal",
                b,
            )
        ]
    if status == "no_path":
        return [
            Issue(
                ERROR,
                "unreachable",
                f"{label}: no path for the robot even after "
                f"{settings.max_replan} safety reductions{reason}",
                "goal",
                b,
            )
        ]
    return [
        Issue(ERROR, "planner_error", f"{label}: the planner answered {status}{reason}", "goal", b)
    ]
