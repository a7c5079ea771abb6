"""Occupancy grids to and from the seed's polygons: plain numpy, no files.

`rasterize` marks a cell occupied when its centre is in the wall band or inside
an obstacle (even-odd). `polygons` goes back: the outermost rings that are all
occupied become the wall band, every other 4-connected component of occupied
cells is traced along its cell edges (a component that encloses free cells is
first cut in two through the middle of that pocket, until none does), and each
outline is simplified (Douglas-Peucker) within one cell, kept only while it
stays simple. So the free space of `rasterize(polygons(grid))` is the grid's
within one cell.

Grids are indexed `[row, col]` with row 0 at y = 0 (the bottom: the image's last
row), cells `resolution` metres square.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from guia_map_editor.geometry import self_crossings, signed_area

Point = tuple[float, float]


@dataclass(frozen=True)
class Outline:
    """What `polygons` found: the wall band (metres) and obstacle polygons (metres, ccw)."""

    wall_m: float
    polygons: list[list[Point]]


def rasterize(
    width_m: float,
    height_m: float,
    wall_m: float,
    polygons: list[list[Point]],
    resolution: float,
) -> np.ndarray:
    """Occupied (True) cells of a map of `width_m` x `height_m` at `resolution`."""
    nx = max(1, int(np.ceil(width_m / resolution - 1e-9)))
    ny = max(1, int(np.ceil(height_m / resolution - 1e-9)))
    xs = (np.arange(nx) + 0.5) * resolution
    ys = (np.arange(ny) + 0.5) * resolution
    x, y = np.meshgrid(xs, ys)
    occupied = (x < wall_m) | (y < wall_m) | (x > width_m - wall_m) | (y > height_m - wall_m)
    for poly in polygons:
        inside = np.zeros_like(occupied)
        n = len(poly)
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i - 1) % n]
            if ay == by:
                continue
            crosses = (ay > y) != (by > y)
            at = (bx - ax) * (y - ay) / (by - ay) + ax
            inside ^= crosses & (x < at)
        occupied |= inside
    return occupied


def wall_rings(occupied: np.ndarray) -> int:
    """How many of the outermost rings of cells are wholly occupied."""
    ny, nx = occupied.shape
    k = 0
    while 2 * (k + 1) < min(nx, ny):
        ring = np.concatenate(
            [
                occupied[k, k : nx - k],
                occupied[ny - 1 - k, k : nx - k],
                occupied[k : ny - k, k],
                occupied[k : ny - k, nx - 1 - k],
            ]
        )
        if not ring.all():
            break
        k += 1
    return k


def _components(mask: np.ndarray) -> list[np.ndarray]:
    """4-connected components of True cells, each as an array of (row, col)."""
    seen = np.zeros_like(mask, dtype=bool)
    ny, nx = mask.shape
    out = []
    for r0, c0 in zip(*np.nonzero(mask), strict=True):
        if seen[r0, c0]:
            continue
        cells = []
        queue = deque([(int(r0), int(c0))])
        seen[r0, c0] = True
        while queue:
            r, c = queue.popleft()
            cells.append((r, c))
            for rr, cc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
                if 0 <= rr < ny and 0 <= cc < nx and mask[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    queue.append((rr, cc))
        out.append(np.array(cells))
    return out


def _pocket(cells: np.ndarray) -> tuple[int, int] | None:
    """The row span (first, last) of a pocket of free cells the component encloses, if any."""
    r0, c0 = cells.min(axis=0) - 1
    r1, c1 = cells.max(axis=0) + 1
    box = np.zeros((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
    box[cells[:, 0] - r0, cells[:, 1] - c0] = True
    outside = ~box
    reached = np.zeros_like(box)
    queue = deque([(0, 0)])
    reached[0, 0] = True
    h, w = box.shape
    while queue:
        r, c = queue.popleft()
        for rr, cc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= rr < h and 0 <= cc < w and outside[rr, cc] and not reached[rr, cc]:
                reached[rr, cc] = True
                queue.append((rr, cc))
    pocket = outside & ~reached
    if not pocket.any():
        return None
    rows = np.nonzero(pocket.any(axis=1))[0]
    return int(rows[0] + r0), int(rows[-1] + r0)


def _simple_pieces(cells: np.ndarray, shape: tuple[int, int]) -> list[np.ndarray]:
    """The component cut through its pockets until no piece encloses free cells."""
    out = []
    todo = [cells]
    while todo:
        piece = todo.pop()
        span = _pocket(piece)
        if span is None:
            out.append(piece)
            continue
        cut = (span[0] + span[1] + 1) // 2
        mask = np.zeros(shape, dtype=bool)
        mask[piece[:, 0], piece[:, 1]] = True
        below, above = mask.copy(), mask.copy()
        below[cut:, :] = False
        above[:cut, :] = False
        for half in (below, above):
            todo.extend(_components(half))
    return out


def _trace(cells: np.ndarray) -> list[list[tuple[int, int]]]:
    """The outlines of a set of cells along their edges, interior on the left
    (counter-clockwise), as lattice corners (col, row); a corner two outlines
    pass is left by the left turn, so each outline is simple."""
    inside = {(int(r), int(c)) for r, c in cells}
    edges: dict[tuple[int, int], list[tuple[int, int]]] = {}

    def add(a: tuple[int, int], b: tuple[int, int]) -> None:
        edges.setdefault(a, []).append(b)

    for r, c in inside:
        if (r - 1, c) not in inside:
            add((c, r), (c + 1, r))
        if (r, c + 1) not in inside:
            add((c + 1, r), (c + 1, r + 1))
        if (r + 1, c) not in inside:
            add((c + 1, r + 1), (c, r + 1))
        if (r, c - 1) not in inside:
            add((c, r + 1), (c, r))
    loops = []
    while edges:
        start = next(iter(edges))
        loop = [start]
        at, prev = start, None
        while True:
            outs = edges[at]
            if len(outs) == 1 or prev is None:
                nxt = outs.pop(0)
            else:
                # Prefer the left turn: (dx, dy) turned left is (-dy, dx).
                dx, dy = at[0] - prev[0], at[1] - prev[1]
                left = (at[0] - dy, at[1] + dx)
                nxt = left if left in outs else outs[0]
                outs.remove(nxt)
            if not outs:
                del edges[at]
            prev, at = at, nxt
            if at == start:
                break
            loop.append(at)
        loops.append(loop)
    return loops


def _drop_collinear(loop: list[Point]) -> list[Point]:
    out = []
    n = len(loop)
    for i in range(n):
        a, b, c = loop[i - 1], loop[i], loop[(i + 1) % n]
        if (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]) != 0:
            out.append(b)
    return out


def _douglas_peucker(points: list[Point], tol: float) -> list[Point]:
    if len(points) < 3:
        return points
    a, b = np.array(points[0]), np.array(points[-1])
    d = b - a
    norm = float(np.hypot(*d))
    pts = np.array(points[1:-1])
    if norm == 0.0:
        dist = np.hypot(*(pts - a).T)
    else:
        dist = np.abs(d[0] * (pts[:, 1] - a[1]) - d[1] * (pts[:, 0] - a[0])) / norm
    k = int(np.argmax(dist))
    if dist[k] <= tol:
        return [points[0], points[-1]]
    left = _douglas_peucker(points[: k + 2], tol)
    right = _douglas_peucker(points[k + 1 :], tol)
    return left[:-1] + right


def _simplify_loop(loop: list[Point], tol: float) -> list[Point]:
    if len(loop) <= 4:
        return loop
    # Split the closed loop at its two farthest-apart vertices (first and the one
    # farthest from it) and simplify each half.
    arr = np.array(loop)
    far = int(np.argmax(np.hypot(*(arr - arr[0]).T)))
    first = _douglas_peucker(loop[: far + 1], tol)
    second = _douglas_peucker(loop[far:] + [loop[0]], tol)
    return first[:-1] + second[:-1]


def polygons(occupied: np.ndarray, resolution: float) -> Outline:
    """The wall band and obstacle polygons (metres, ccw) of an occupancy grid."""
    rings = wall_rings(occupied)
    inner = occupied.copy()
    ny, nx = inner.shape
    inner[:rings, :] = False
    inner[ny - rings :, :] = False
    inner[:, :rings] = False
    inner[:, nx - rings :] = False
    out: list[list[Point]] = []
    tol = resolution
    for component in _components(inner):
        for piece in _simple_pieces(component, inner.shape):
            for loop in _trace(piece):
                corners = [(c * resolution, r * resolution) for c, r in loop]
                exact = _drop_collinear(corners)
                if signed_area(exact) <= 0:
                    continue
                simple = _simplify_loop(exact, tol)
                kept = len(simple) >= 3 and signed_area(simple) > 0 and not self_crossings(simple)
                out.append(simple if kept else exact)
    return Outline(wall_m=rings * resolution, polygons=out)
