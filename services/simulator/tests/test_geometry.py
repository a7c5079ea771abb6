from __future__ import annotations

import math

import numpy as np
import pytest
from guia_sim.geometry import (
    cast_rays_circles,
    cast_rays_segments,
    point_segments_distance,
    points_in_polygons,
    polygon_segments,
    wrap_angle,
)


def test_rays_hit_the_nearest_segment_and_miss_behind_or_beside():
    segments = polygon_segments([[(2, -1), (3, -1), (3, 1), (2, 1)]])
    origins = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 5.0]])
    angles = np.array([0.0, math.pi, math.atan2(1, 2), 0.0])
    dirs = np.column_stack((np.cos(angles), np.sin(angles)))
    dist = cast_rays_segments(origins, dirs, segments)
    assert dist[0] == pytest.approx(2.0)
    assert math.isinf(dist[1])  # behind
    assert dist[2] == pytest.approx(math.hypot(2, 1))  # corner counts as a hit
    assert math.isinf(dist[3])  # passes above
    assert math.isinf(cast_rays_segments(origins, dirs, np.zeros((0, 4)))[0])


def test_rays_meet_circles_from_outside_and_inside():
    origins = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 0.0], [5.0, 0.0]])
    dirs = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    centers, radii = np.array([[3.0, 0.0]]), np.array([0.5])
    dist = cast_rays_circles(origins, dirs, centers, radii)
    assert dist[0] == pytest.approx(2.5)
    assert dist[1] == 0.0  # starts inside
    assert math.isinf(dist[2]) and math.isinf(dist[3])  # misses, and behind


def test_distances_and_inside_tests():
    square = [(0, 0), (2, 0), (2, 2), (0, 2)]
    tri = [(5, 5), (6, 5), (5.5, 6)]
    segments = polygon_segments([square, tri])
    owners = np.repeat(np.arange(2), [4, 3])
    assert point_segments_distance(1.0, 3.0, segments).min() == pytest.approx(1.0)
    assert point_segments_distance(3.0, 3.0, segments[:4]).min() == pytest.approx(math.sqrt(2))
    assert list(points_in_polygons(1.0, 1.0, segments, owners, 2)) == [True, False]
    assert list(points_in_polygons(5.5, 5.3, segments, owners, 2)) == [False, True]
    assert list(points_in_polygons(3.0, 1.0, segments, owners, 2)) == [False, False]


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi / 2, -math.pi / 2),
        (7.0, 7.0 - 2 * math.pi),
    ],
)
def test_wrap_angle(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped)


def test_segment_distances_cross_touch_and_pass():
    from guia_sim.geometry import segment_segments_distance

    square = polygon_segments([[(0, 0), (2, 0), (2, 2), (0, 2)]])
    assert segment_segments_distance((-1.0, 1.0), (3.0, 1.0), square) == 0.0  # through it
    assert segment_segments_distance((-1.0, 3.0), (3.0, 3.0), square) == pytest.approx(1.0)
    # Passing a corner diagonally: the corner (2, 2) is the nearest point.
    d = segment_segments_distance((3.0, 2.0), (2.0, 3.0), square)
    assert d == pytest.approx(math.sqrt(2) / 2)
    assert math.isinf(segment_segments_distance((0, 0), (1, 1), np.zeros((0, 4))))
