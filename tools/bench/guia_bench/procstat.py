"""CPU time of processes, their threads and their descendants, from /proc (Linux).

`/proc/<pid>/stat` counts in clock ticks (10 ms): over a 10 s window that is
0.1 % of a core per tick, as coarse as the whole idle budget of a service.
So CPU time is read per thread from `/proc/<pid>/task/<tid>/schedstat`
(nanoseconds on the CPU). A thread that exits inside the window takes its
time with it; `Sample.threads` lets a caller see that it happened.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None


def _parent(pid: int) -> int | None:
    text = _read(Path(f"/proc/{pid}/stat"))
    return int(text[text.rindex(")") + 2 :].split()[1]) if text else None


@dataclass(frozen=True)
class Sample:
    """CPU seconds by (pid, tid) with the thread's name, at one instant."""

    cpu_s: dict[tuple[int, int], float]
    names: dict[tuple[int, int], str]

    @property
    def threads(self) -> set[tuple[int, int]]:
        return set(self.cpu_s)


def sample(pids: list[int]) -> Sample:
    """Every thread of `pids` (not their children: pass `descendants` for that)."""
    cpu: dict[tuple[int, int], float] = {}
    names: dict[tuple[int, int], str] = {}
    for pid in pids:
        try:
            tasks = list(Path(f"/proc/{pid}/task").iterdir())
        except (FileNotFoundError, ProcessLookupError):
            continue
        for task in tasks:
            stat, comm = _read(task / "schedstat"), _read(task / "comm")
            if stat is None or comm is None:
                continue
            key = (pid, int(task.name))
            cpu[key] = int(stat.split()[0]) / 1e9
            names[key] = comm.strip()
    return Sample(cpu, names)


def used_s(before: Sample, after: Sample) -> dict[tuple[int, int], float]:
    """CPU seconds each thread alive at `after` used since `before` (new threads: all of it)."""
    return {k: t - before.cpu_s.get(k, 0.0) for k, t in after.cpu_s.items()}


def descendants(roots: list[int]) -> list[int]:
    """`roots` and every process below them."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            parent = _parent(int(entry.name))
            if parent is not None:
                children.setdefault(parent, []).append(int(entry.name))
    out, todo = [], list(roots)
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += children.get(pid, [])
    return out
