"""Zones: simple polygons only, refused with the zone's name otherwise."""

from __future__ import annotations

import argparse

import pytest
from guia_safety.params import add_safety_args, monitor_params
from guia_safety.zones import Action, Zone, ZoneError, check_simple_polygon, rectangle

SQUARE = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))


@pytest.mark.parametrize(
    ("points", "why"),
    [
        (((0.0, 0.0), (1.0, 0.0)), "at least 3"),
        ((), "at least 3"),
        (((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)), "(fold back|zero area)"),
        (((0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)), "cross"),  # a bowtie
        (((0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0), (1.0, 0.0)), "cross"),
        (((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)), "same"),
        (((0.0, 0.0), (2.0, 0.0), (1.0, 0.0), (1.0, 1.0)), "fold back"),
        (((0.0, 0.0), (float("nan"), 0.0), (1.0, 1.0)), "not finite"),
    ],
)
def test_not_a_simple_polygon_is_refused_naming_the_zone(points, why):
    with pytest.raises(ZoneError, match=f"zone 'front'.*{why}"):
        check_simple_polygon(points, "front")


def test_simple_polygons_pass_either_way_round():
    check_simple_polygon(SQUARE, "square")
    check_simple_polygon(tuple(reversed(SQUARE)), "square")
    # Concave (an L) is simple too.
    check_simple_polygon(((0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)), "ell")


def test_contains_inside_boundary_and_outside():
    zone = Zone("z", Action.STOP, rectangle(0.0, 0.3, 0.2))
    assert zone.contains(0.1, 0.0) and zone.contains(0.3, 0.2)  # on a corner counts
    assert not zone.contains(0.31, 0.0) and not zone.contains(-0.01, 0.0)
    ell = Zone("ell", Action.STOP, ((0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)))
    assert ell.contains(0.5, 1.5) and not ell.contains(1.5, 1.5)


def test_zone_parameters_are_checked():
    with pytest.raises(ZoneError, match="'s'.*approach_time_s"):
        Zone("s", Action.APPROACH, SQUARE, approach_time_s=0.0)
    with pytest.raises(ZoneError, match="'s'.*max_speed_m_s"):
        Zone("s", Action.SLOW, SQUARE, max_speed_m_s=-1.0)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_safety_args(parser)
    return parser.parse_args(list(argv))


def test_flags_default_to_the_three_zones_for_the_radius():
    params = monitor_params(parse(), robot_radius_m=0.19)
    assert params is not None
    assert [z.name for z in params.zones] == ["stop", "slow", "approach"]
    assert monitor_params(parse("--safety-monitor=false"), robot_radius_m=0.19) is None


def test_flags_give_a_zone_and_switch_one_off():
    params = monitor_params(
        parse("--safety-stop-zone=0.3,-0.2,0.3,0.2,-0.3,0.2,-0.3,-0.2", "--safety-slow-zone="),
        robot_radius_m=0.19,
    )
    assert params is not None
    assert [z.name for z in params.zones] == ["stop", "approach"]
    assert params.zones[0].polygon[1] == (0.3, 0.2)


def test_a_bowtie_flag_is_refused_naming_flag_and_zone():
    with pytest.raises(ZoneError, match=r"--safety-stop-zone: zone 'stop': edges 1 and 3 cross"):
        monitor_params(parse("--safety-stop-zone=0,0,1,1,1,0,0,1"), robot_radius_m=0.19)
    with pytest.raises(ZoneError, match=r"--safety-slow-zone: zone 'slow': 3 numbers"):
        monitor_params(parse("--safety-slow-zone=0,0,1"), robot_radius_m=0.19)


def test_doctests_pass():
    import doctest

    import guia_safety.monitor
    import guia_safety.zones

    for module in (guia_safety.zones, guia_safety.monitor):
        result = doctest.testmod(module)
        assert result.attempted >= 3 and result.failed == 0, module.__name__
