"""The static part of the world: map polygons and the wall band, ready for queries.

Glass cases (`MapPolygon.glass`) are bodies like any polygon (`clearance`,
`path_clear`, `segments`) but not in `sight_segments`, what the range
sensors' rays meet.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import (
    box_segments,
    point_segments_distance,
    points_in_polygons,
    polygon_segments,
    segment_segments_distance,
)
from .mapfile import MapModel


class StaticScene:
    """Segments of every map polygon plus the inner faces of the walls."""

    def __init__(self, model: MapModel) -> None:
        self.model = model
        self.box = model.free_box_m()
        polygons = [p.points_m for p in model.polygons]
        self.polygon_segments = polygon_segments(polygons)
        sizes = [len(p) for p in polygons]
        self.owners = np.repeat(np.arange(len(polygons)), sizes).astype(np.intp)
        self.polygon_count = len(polygons)
        glass = np.repeat(np.array([p.glass for p in model.polygons], dtype=bool), sizes)
        walls = box_segments(self.box)
        # What a disc meets: the polygons and the faces of the wall band.
        self.segments = np.vstack((self.polygon_segments, walls))
        # What a range sensor's ray meets: the same without the glass cases.
        self.opaque_polygon_segments = self.polygon_segments[~glass]
        self.sight_segments = np.vstack((self.opaque_polygon_segments, walls))
        self.has_glass = bool(glass.any())

    def clearance(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest static obstacle; negative when inside one."""
        x0, y0, x1, y1 = self.box
        to_walls = min(x_m - x0, x1 - x_m, y_m - y0, y1 - y_m)
        if to_walls <= 0:
            return to_walls
        return min(to_walls, self.polygon_clearance(x_m, y_m))

    def polygon_clearance(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest polygon (not the walls); negative inside."""
        if self.polygon_count == 0:
            return math.inf
        edge = float(point_segments_distance(x_m, y_m, self.polygon_segments).min())
        inside = points_in_polygons(
            x_m, y_m, self.polygon_segments, self.owners, self.polygon_count
        )
        return -edge if inside.any() else edge

    def path_clear(
        self, start: tuple[float, float], end: tuple[float, float], radius_m: float
    ) -> bool:
        """True when a disc of `radius_m` can slide straight from start to end."""
        # The free box is convex: both ends inside it keep the whole segment inside.
        for x, y in (start, end):
            if self.clearance(x, y) < radius_m:
                return False
        if self.polygon_count == 0:
            return True
        return segment_segments_distance(start, end, self.polygon_segments) >= radius_m
