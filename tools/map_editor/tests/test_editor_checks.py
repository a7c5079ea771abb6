"""The live checks: self-intersection, outside the map, goals in obstacles, and friends."""

from __future__ import annotations

import math
import random
from fractions import Fraction
from pathlib import Path

import pytest
from guia_map_editor.checks import check_all, check_map, check_tour
from guia_map_editor.fileformats import parse_map, parse_tour
from guia_map_editor.geometry import Where, locate, segment_intersection, self_crossings
from guia_map_editor.model import Case, MapDoc, Obstacle, Tour, TourGoal

DATA = Path(__file__).parent / "data"
SQUARE = [(100.0, 100.0), (300.0, 100.0), (300.0, 300.0), (100.0, 300.0)]


def doc_with(*polygons, cases=()):
    return MapDoc(
        id="m",
        ancho=1000,
        alto=1000,
        pxcm=1,
        pared=10,
        obstacles=[Obstacle(points=list(p)) for p in polygons],
        cases=[Case(id=i, points=list(p)) for i, p in cases],
    )


def codes(issues):
    return sorted(i.code for i in issues)


def test_a_clean_map_has_no_issues():
    assert check_map(doc_with(SQUARE, cases=[("V1", [(500, 500), (600, 500), (550, 600)])])) == []


def test_bowtie_is_flagged_with_the_crossing_point():
    bowtie = [(100, 100), (300, 300), (300, 100), (100, 300)]
    [issue] = check_map(doc_with(bowtie))
    assert issue.code == "self_intersection" and issue.level == "error"
    assert (issue.kind, issue.index) == ("obstacle", 0)
    assert issue.marks == [(200.0, 200.0)]
    assert "edge 1-2 meets edge 3-4 at (200, 200)" in issue.message


def test_spike_folding_back_is_a_self_intersection():
    spike = [(100, 100), (300, 100), (200, 100), (200, 300)]
    assert "self_intersection" in codes(check_map(doc_with(spike)))


def test_touching_itself_at_a_vertex_is_a_self_intersection():
    # A figure eight sharing vertex (200, 200).
    eight = [(100, 100), (200, 200), (300, 100), (300, 300), (200, 200), (100, 300)]
    issues = check_map(doc_with(eight))
    assert codes(issues) == ["self_intersection"]
    assert "vertices 2 and 5 meet at (200, 200)" in issues[0].message


def test_straight_collinear_vertex_is_fine():
    assert check_map(doc_with([(100, 100), (200, 100), (300, 100), (300, 300), (100, 300)])) == []


def test_repeated_consecutive_vertex_and_too_few_points_and_zero_area():
    assert codes(check_map(doc_with([(1, 1), (1, 1), (5, 1), (5, 5)]))) == ["repeated_vertex"]
    assert codes(check_map(doc_with([(1, 1), (5, 5)]))) == ["too_few_points"]
    assert codes(check_map(doc_with([(1, 1), (2, 2), (3, 3)]))) == ["zero_area"]


def test_polygon_outside_the_map_names_the_vertex():
    [issue] = check_map(doc_with([(900, 900), (1100, 900), (950, 990)]))
    assert issue.code == "outside_map"
    assert "vertex 2 (1100, 900)" in issue.message
    assert issue.marks == [(1100, 900)]


def test_case_ids_must_be_present_and_unique():
    tri = [(500, 500), (600, 500), (550, 600)]
    assert codes(check_map(doc_with(cases=[("", tri)]))) == ["empty_id"]
    assert codes(check_map(doc_with(cases=[("V", tri), ("V", SQUARE)]))) == ["duplicate_id"] * 2


def test_bad_map_attributes():
    doc = doc_with()
    doc.pxcm = 0
    doc.id = " "
    assert codes(check_map(doc)) == ["bad_attribute", "bad_attribute"]
    doc = doc_with()
    doc.pared = 600  # 600 cm of wall on each side of a 1000-unit (10 m at pxcm 1) map
    assert "leaves no free space" in check_map(doc)[0].message


def goal(id_, x, y, **kw):
    return TourGoal(id=id_, x=x, y=y, **kw)


def test_goal_inside_or_on_an_obstacle_is_an_error():
    doc = doc_with(SQUARE, cases=[("V1", [(500, 500), (600, 500), (550, 600)])])
    tour = Tour(
        goals=[goal("a", 200, 200), goal("b", 300, 200), goal("V1", 550, 700, tipo="vitrina")]
    )
    issues = check_tour(tour, doc)
    assert [(i.code, i.index) for i in issues] == [("goal_in_obstacle", 0), ("goal_in_obstacle", 1)]
    assert "inside obstacle 1" in issues[0].message


def test_goal_outside_map_in_wall_and_other_warnings():
    doc = doc_with(cases=[("V1", [(500, 500), (600, 500), (550, 600)])])
    tour = Tour(
        goals=[
            goal("out", -5, 10),
            goal("wall", 5, 500),
            goal("V2", 800, 800, tipo="vitrina", sonido="nope"),
            goal("dup", 700, 700, tiempo_salida=-1),
            goal("dup", 710, 700),
        ]
    )
    issues = check_tour(tour, doc, sound_ids=["hola"])
    assert [(i.level, i.code, i.index) for i in issues] == [
        ("error", "goal_outside_map", 0),
        ("warning", "goal_in_wall", 1),
        ("warning", "unknown_case", 2),
        ("warning", "unknown_sound", 2),
        ("warning", "duplicate_id", 3),
        ("warning", "negative_leave_time", 3),
        ("warning", "duplicate_id", 4),
    ]


def test_fig37_puerta_case_crosses_itself_as_printed_in_the_seed():
    # The seed's Fig 37 "puerta": edge (430,1460)-(380,2080) crosses edge (90,2100)-(450,1440).
    doc, _ = parse_map((DATA / "fig37.xml").read_bytes(), "fig37.xml")
    tour, _ = parse_tour((DATA / "fig37_tour.xml").read_bytes(), "t.xml")
    issues = check_all(doc, tour)
    assert [(i.code, i.kind, i.index) for i in issues] == [("self_intersection", "case", 1)]


def test_locate_and_segment_intersection_against_brute_force():
    rng = random.Random(7)
    poly = [(0, 0), (10, 0), (10, 10), (5, 4), (0, 10)]  # non-convex
    for _ in range(2000):
        p = (rng.randint(-2, 12), rng.randint(-2, 12))
        where = locate(p, poly)
        # Brute force: split the polygon into two convex pieces and test half-planes.
        left = [(0, 0), (5, 0), (5, 4), (0, 10)]
        right = [(5, 0), (10, 0), (10, 10), (5, 4)]

        def in_convex(q, c):
            signs = [
                (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
                for a, b in zip(c, c[1:] + c[:1], strict=True)
            ]
            return all(s >= 0 for s in signs)

        inside_or_on = in_convex(p, left) or in_convex(p, right)
        assert (where is not Where.OUTSIDE) == inside_or_on, p
    assert segment_intersection((0, 0), (4, 0), (2, 0), (6, 0)) is not None  # overlap
    assert segment_intersection((0, 0), (4, 0), (4, 0), (6, 3)) == (4.0, 0.0)  # touch
    assert segment_intersection((0, 0), (4, 0), (5, 0), (6, 0)) is None


def _crossings_reference(points):
    """An independent crossing test: exact rationals, parametric segments."""
    pts = [(Fraction(x), Fraction(y)) for x, y in points]
    n = len(pts)

    def meet(a, b, c, d):
        r = (b[0] - a[0], b[1] - a[1])
        s = (d[0] - c[0], d[1] - c[1])
        den = r[0] * s[1] - r[1] * s[0]
        qp = (c[0] - a[0], c[1] - a[1])
        if den != 0:
            t = (qp[0] * s[1] - qp[1] * s[0]) / den
            u = (qp[0] * r[1] - qp[1] * r[0]) / den
            return 0 <= t <= 1 and 0 <= u <= 1
        if qp[0] * r[1] - qp[1] * r[0] != 0:
            return False  # parallel, not on one line
        rr = r[0] * r[0] + r[1] * r[1]
        t0 = (qp[0] * r[0] + qp[1] * r[1]) / rr
        t1 = t0 + (s[0] * r[0] + s[1] * r[1]) / rr
        return max(min(t0, t1), 0) <= min(max(t0, t1), 1)

    bad = False
    for i in range(n):
        for j in range(i + 1, n):
            a, b = pts[i], pts[(i + 1) % n]
            c, d = pts[j], pts[(j + 1) % n]
            if j == i + 1 or (i == 0 and j == n - 1):
                # Adjacent: they share one vertex; they must not overlap beyond it.
                shared = b if j == i + 1 else a
                other_a = a if j == i + 1 else b
                other_c = d if j == i + 1 else c
                u = (other_a[0] - shared[0], other_a[1] - shared[1])
                v = (other_c[0] - shared[0], other_c[1] - shared[1])
                if u[0] * v[1] - u[1] * v[0] == 0 and u[0] * v[0] + u[1] * v[1] > 0:
                    bad = True
            elif meet(a, b, c, d):
                bad = True
    return bad


@pytest.mark.parametrize("seed", range(6))
def test_self_crossings_agree_with_an_exact_reference(seed):
    # Small integer coordinates make touching, collinear and repeated cases common.
    rng = random.Random(seed)
    for _ in range(400):
        n = rng.randint(3, 7)
        poly = [(rng.randint(0, 6), rng.randint(0, 6)) for _ in range(n)]
        if len(set(poly)) != n:
            continue  # repeated vertices are reported separately
        assert bool(self_crossings(poly)) == _crossings_reference(poly), poly


def test_random_star_polygons_are_simple():
    # Points in angular order around a centre, no angular gap over 180 degrees, form a
    # simple (star-shaped) polygon: no crossings.
    rng = random.Random(3)
    for n in (3, 4, 5, 8, 12, 40):
        step = 2 * math.pi / n
        angles = [k * step + rng.uniform(0, 0.9 * step) for k in range(n)]
        radii = [rng.uniform(50, 300) for _ in angles]
        poly = [
            (500 + r * math.cos(a), 500 + r * math.sin(a))
            for a, r in zip(angles, radii, strict=True)
        ]
        assert self_crossings(poly) == [], n


def test_beacons_are_checked_as_the_map_service_refuses_them():
    from guia_map_editor.model import Beacon

    doc = doc_with(SQUARE, cases=[("V1", [(500, 500), (600, 500), (600, 600)])])
    doc.beacons = [
        Beacon("b1", 15, 15),  # fine: in the wall band, on the wall
        Beacon("b2", 200, 200),  # inside the obstacle
        Beacon("b3", 590, 520),  # inside the case
        Beacon("b1", 1200, 10),  # outside, and a repeated id
        Beacon(" ", 20, 20),  # no id
    ]
    issues = [i for i in check_map(doc) if i.kind == "beacon"]
    by_index = {}
    for issue in issues:
        by_index.setdefault(issue.index, []).append(issue.code)
    assert by_index == {
        0: ["duplicate_id"],
        1: ["beacon_in_obstacle"],
        2: ["beacon_in_obstacle"],
        3: ["duplicate_id", "beacon_outside_map"],
        4: ["empty_id"],
    }
    assert all(i.level == "error" for i in issues)
    assert "inside case 'V1'" in next(i.message for i in issues if i.index == 2)
    assert issues[0].marks == [(15, 15)]


def test_shipped_museum_maps_check_clean():
    repo = Path(__file__).resolve().parents[3]
    for name in ("map.xml", "map_beacons.xml"):
        path = repo / "maps" / "museo" / name
        doc, _ = parse_map(path.read_bytes(), str(path))
        assert [i.message for i in check_map(doc) if i.level == "error"] == [], name
        assert sum(c.glass for c in doc.cases) == 3
    assert len(doc.beacons) == 6
