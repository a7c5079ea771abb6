"""Chaos in a scenario run: one service SIGKILLed while the robot drives, and
what the robot did about it (issue 18's table).

`Chaos.poll` is called from the run's loop. At a seeded moment of the tour
(somewhere in `window_s` after the guide started) it waits for the robot to
drive faster than `min_speed_m_s`, slows the simulated world to real time
(a robot's world does not pause for a dead process; at 10x a millisecond of
wall latency would be ten of the robot's), kills the service, and watches:
how long until the true speed falls under `STOPPED_M_S`, how far the robot
drove meanwhile ("blind"), and how long until the launcher had the service
back. Once it is back and the robot has had `SETTLE_S` to show what it does,
the world goes back to the run's speedup.

Figures come from the simulator's true poses (sim seconds), so they hold
whatever the machine's load.
"""

from __future__ import annotations

import math
import os
import random
import signal
import time
from dataclasses import asdict, dataclass

from guia.sim.v1 import sim_pb2
from guia_mesh import MeshError, keys

# A robot slower than this has stopped (m/s, true speed).
STOPPED_M_S = 0.02
# Watched this long (sim s) after the kill for the stop, then until the service is back.
WATCH_S = 3.0
# After the service is back, this long (sim s) more at real time before speeding up.
SETTLE_S = 1.0
# A service not back within this (wall s) is reported as never back.
BACK_TIMEOUT_S = 30.0


@dataclass
class KillResult:
    service: str
    killed_at_s: float  # sim s since the guide started
    speed_m_s: float  # true speed at the kill
    stop_s: float | None  # until the true speed stayed under STOPPED_M_S (None: it did not)
    blind_m: float  # driven from the kill until it stopped (or until back, if it did not)
    back_s: float | None  # until the service's liveliness token was up again
    restarts: int
    # (sim s from the kill, true speed) of each pose interval for WATCH_S after it.
    speeds: list[tuple[float, float]]

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        for k, v in out.items():
            if isinstance(v, float):
                out[k] = round(v, 3)
        out["speeds"] = [[round(t, 2), round(v, 3)] for t, v in self.speeds]
        return out


def travel(poses: list[tuple[float, float, float]], t0: float, t1: float) -> float:
    """Distance along the true poses stamped within [t0, t1]."""
    pts = [(x, y) for t, x, y in poses if t0 - 1e-9 <= t <= t1 + 1e-9]
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:], strict=False))


def speed_series(poses: list[tuple[float, float, float]]) -> list[tuple[float, float]]:
    """(end stamp, mean speed) of each interval between poses."""
    out = []
    for (ta, xa, ya), (tb, xb, yb) in zip(poses, poses[1:], strict=False):
        if tb > ta:
            out.append((tb, math.hypot(xb - xa, yb - ya) / (tb - ta)))
    return out


def stop_time(poses: list[tuple[float, float, float]], t_kill: float, until: float) -> float | None:
    """Sim s from `t_kill` until the true speed first fell under STOPPED_M_S
    (the end of the first slow interval: an upper bound at the pose period's
    resolution); None when it did not by `until`. It may drive again after
    that: the service came back and the tour went on."""
    for t, v in speed_series(poses):
        if t_kill < t <= until and v < STOPPED_M_S:
            return t - t_kill
    return None


class Chaos:
    def __init__(
        self,
        service: str,
        alive_name: str,
        *,
        seed: int,
        window_s: tuple[float, float] = (5.0, 60.0),
        min_speed_m_s: float = 0.2,
        speedup: float,
        can_slow: bool,
    ) -> None:
        self.service = service
        self.alive_name = alive_name
        self.at_s = random.Random(seed).uniform(*window_s)
        self.min_speed_m_s = min_speed_m_s
        self.speedup = speedup
        self.can_slow = can_slow
        self.phase = "waiting"  # waiting, slowed, killed, back, done
        self.t_start = 0.0
        self.t_kill = 0.0
        self.wall_kill = 0.0
        self.t_back: float | None = None
        self._slowed_wall = 0.0
        self.result: KillResult | None = None
        self.error = ""

    def _set_speedup(self, obs, speedup: float) -> None:  # type: ignore[no-untyped-def]
        if not self.can_slow or math.isclose(self.speedup, 1.0):
            return  # the emulated PIC's world has no sim/control; a 1x run needs none
        req = sim_pb2.SimControl(action=sim_pb2.SIM_ACTION_SET_SPEEDUP, speedup=speedup)
        try:
            obs.node.query(keys.SIM_CONTROL, req, sim_pb2.SimControlReply, timeout_s=3.0)
        except MeshError as err:
            self.error = f"chaos: could not set the speedup to {speedup}: {err}"

    def _speed(self, obs) -> float:  # type: ignore[no-untyped-def]
        with obs.lock:
            poses = obs.true_poses[-4:]
        series = speed_series(poses)
        return series[-1][1] if series else 0.0

    def poll(self, now: float, t_start: float, obs, stack) -> None:  # type: ignore[no-untyped-def]
        """One look from the run's loop (`now`: sim s)."""
        self.t_start = t_start
        if self.phase == "waiting":
            if now - t_start >= self.at_s and self._speed(obs) > self.min_speed_m_s:
                self._set_speedup(obs, 1.0)
                self.phase = "slowed"
                self._slowed_wall = time.monotonic()
        elif self.phase == "slowed":
            # Let real time settle in (the clock's followers extrapolate at the new rate).
            if time.monotonic() - self._slowed_wall < 0.5:
                return
            if self._speed(obs) <= self.min_speed_m_s:
                return  # it slowed for a corner or a visitor: wait for it to drive again
            pid = next(
                (s["pid"] for s in stack.launcher.status() if s["service"] == self.service), None
            )
            if pid is None:
                self.error = f"chaos: {self.service} is not running, nothing to kill"
                self.phase = "done"
                return
            self.t_kill = obs.node.clock.now()
            self.wall_kill = time.monotonic()
            os.kill(int(pid), signal.SIGKILL)
            self.phase = "killed"
        elif self.phase == "killed":
            if self.t_back is None:
                if self.alive_name in obs.alive() and self._restarts(stack) > 0:
                    self.t_back = obs.node.clock.now()
                elif time.monotonic() - self.wall_kill > BACK_TIMEOUT_S:
                    self.finish(obs, stack, now)
                    return
            settled = self.t_back is not None and now >= self.t_back + SETTLE_S
            if settled and now >= self.t_kill + WATCH_S:
                self.finish(obs, stack, now)

    def _restarts(self, stack) -> int:  # type: ignore[no-untyped-def]
        return int(
            next(
                (s["restarts"] for s in stack.launcher.status() if s["service"] == self.service), 0
            )
        )

    def finish(self, obs, stack, now: float) -> None:  # type: ignore[no-untyped-def]
        """The figures of the kill (the run's loop calls it too, if the tour ended first)."""
        with obs.lock:
            poses = [p for p in obs.true_poses if p[0] >= self.t_kill - 0.5]
        before = [(t, v) for t, v in speed_series(poses) if t <= self.t_kill + 1e-9]
        stop = stop_time(poses, self.t_kill, self.t_kill + WATCH_S)
        end = self.t_kill + stop if stop is not None else (self.t_back or now)
        self.result = KillResult(
            service=self.service,
            killed_at_s=self.t_kill - self.t_start,
            speed_m_s=before[-1][1] if before else 0.0,
            stop_s=stop,
            blind_m=travel(poses, self.t_kill, end),
            back_s=None if self.t_back is None else self.t_back - self.t_kill,
            restarts=self._restarts(stack),
            speeds=[
                (t - self.t_kill, v)
                for t, v in speed_series(poses)
                if self.t_kill < t <= self.t_kill + WATCH_S
            ],
        )
        self._set_speedup(obs, self.speedup)
        self.phase = "done"
