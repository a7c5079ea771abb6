"""The monitor's caps: stop, slow, approach; never wedged; readings as the ring gives them."""

from __future__ import annotations

import math

import pytest
from guia_safety.monitor import CollisionMonitor, MonitorParams, RangeReading, default_zones
from guia_safety.zones import Action, Zone, rectangle

R = 0.19
HOME = (0.0, 0.0, 0.0)


def monitor(**kw) -> CollisionMonitor:
    return CollisionMonitor(MonitorParams(robot_radius_m=R, **kw))


def seen(m: CollisionMonitor, *readings: tuple[float, float], t: float = 0.0, pose=HOME) -> None:
    """Readings (bearing, range from the rim), sensor index in order."""
    m.observe(
        [RangeReading(i, b, r, True) for i, (b, r) in enumerate(readings)], pose=pose, stamp_s=t
    )


def test_nothing_near_lets_everything_through():
    m = monitor()
    seen(m, (0.0, 1.9), (math.pi, 1.9))
    d = m.limit(0.5, 0.3, pose=HOME, stamp_s=0.05)
    assert (d.linear_m_s, d.angular_rad_s, d.holding, d.action) == (0.5, 0.3, False, Action.NONE)


def test_stop_zone_holds_forward_and_allows_turning_and_backing_off():
    m = monitor()
    seen(m, (0.0, 0.04))
    d = m.limit(0.4, 0.2, pose=HOME, stamp_s=0.0)
    assert d.linear_m_s == 0.0 and d.angular_rad_s == 0.2
    assert d.stopped and d.action is Action.STOP and d.zone == "stop" and d.acting.reading == 0
    assert d.acting.range_m == pytest.approx(0.04)
    # Turning in place and backing off: through untouched.
    assert m.limit(0.0, 1.5, pose=HOME, stamp_s=0.0).angular_rad_s == 1.5
    back = m.limit(-0.3, -0.5, pose=HOME, stamp_s=0.0)
    assert (back.linear_m_s, back.angular_rad_s, back.holding) == (-0.3, -0.5, False)


def test_a_reading_behind_holds_reverse_only():
    m = monitor()
    seen(m, (math.pi, 0.05))
    assert m.limit(-0.2, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.0
    assert m.limit(0.4, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.4


def test_stopped_robot_turned_away_goes_on():
    m = monitor()
    seen(m, (0.0, 0.04))
    assert m.limit(0.3, 0.0, pose=HOME, stamp_s=0.0).stopped
    # Turned 90 degrees left in place (the odometry says so), before any new scan:
    # the point is now on its right, beside the course.
    turned = (0.0, 0.0, math.pi / 2)
    d = m.limit(0.3, 0.0, pose=turned, stamp_s=0.05)
    assert d.linear_m_s == 0.3 and not d.holding


def test_slow_zone_caps_at_its_speed():
    m = monitor()
    seen(m, (0.0, 0.4))  # 0.59 m ahead of the centre: slow zone, not stop
    d = m.limit(0.5, 0.0, pose=HOME, stamp_s=0.0)
    assert d.linear_m_s <= 0.3 and d.holding
    slow_only = monitor(zones=(Zone("s", Action.SLOW, rectangle(-1, 1, 0.3), max_speed_m_s=0.25),))
    seen(slow_only, (0.0, 0.4))
    d = slow_only.limit(0.5, 0.0, pose=HOME, stamp_s=0.0)
    assert (d.linear_m_s, d.action, d.zone) == (0.25, Action.SLOW, "s")
    assert slow_only.limit(0.2, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.2


def test_approach_keeps_the_time_to_contact():
    zones = (Zone("a", Action.APPROACH, rectangle(-2, 2, 0.4), approach_time_s=1.0),)
    m = monitor(zones=zones, contact_margin_m=0.0)
    seen(m, (0.0, 0.30))  # straight ahead, 0.30 m from the rim
    d = m.limit(0.5, 0.0, pose=HOME, stamp_s=0.0)
    assert d.linear_m_s == pytest.approx(0.30 / 1.0) and d.action is Action.APPROACH
    # At the capped speed the contact is approach_time_s away.
    assert 0.30 / d.linear_m_s == pytest.approx(1.0)
    # A point beside the course (farther off the axis than the disc) never caps.
    m2 = monitor(zones=zones, contact_margin_m=0.0)
    seen(m2, (math.radians(60), 0.1))
    assert m2.limit(0.5, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.5


def test_closer_point_gives_the_lower_approach_cap_as_the_robot_drives_on():
    zones = (Zone("a", Action.APPROACH, rectangle(-2, 2, 0.4), approach_time_s=2.0),)
    m = monitor(zones=zones, contact_margin_m=0.0)
    seen(m, (0.0, 1.0))
    far = m.limit(0.5, 0.0, pose=HOME, stamp_s=0.0).linear_m_s
    # 0.4 m further on by odometry, no new scan yet: the point is 0.6 m off.
    near = m.limit(0.5, 0.0, pose=(0.4, 0.0, 0.0), stamp_s=0.1).linear_m_s
    assert far == pytest.approx(0.5) and near == pytest.approx(0.6 / 2.0)


def test_missed_echo_does_not_clear_a_point_at_once():
    m = monitor(echo_hold_s=0.25)
    seen(m, (0.0, 0.05), t=0.0)
    m.observe([RangeReading(0, 0.0, 2.0, False)], pose=HOME, stamp_s=0.1)
    assert m.limit(0.3, 0.0, pose=HOME, stamp_s=0.1).stopped
    m.observe([RangeReading(0, 0.0, 2.0, False)], pose=HOME, stamp_s=0.3)
    assert not m.limit(0.3, 0.0, pose=HOME, stamp_s=0.3).holding


def test_no_scan_holds_both_ways_and_a_scan_releases():
    m = monitor(scan_timeout_s=0.5)
    d = m.limit(0.3, 0.0, pose=HOME, stamp_s=0.0)
    assert d.stopped and d.action is Action.NO_SCAN
    assert m.limit(-0.3, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.0
    assert m.limit(0.0, 1.0, pose=HOME, stamp_s=0.0).angular_rad_s == 1.0
    seen(m, (0.0, 1.9), t=1.0)
    assert m.limit(0.3, 0.0, pose=HOME, stamp_s=1.2).linear_m_s == 0.3
    assert m.limit(0.3, 0.0, pose=HOME, stamp_s=1.6).action is Action.NO_SCAN


def test_beam_edges_count():
    zones = (Zone("stop", Action.STOP, rectangle(0.0, 0.5, 0.2)),)
    narrow = CollisionMonitor(MonitorParams(robot_radius_m=R, zones=zones, beam_points=1))
    wide = CollisionMonitor(MonitorParams(robot_radius_m=R, zones=zones, beam_points=3))
    # A sensor at 40 degrees with a 0.35 rad cone: its axis point is outside the
    # zone (y 0.21), its inner edge inside.
    reading = RangeReading(0, math.radians(40), 0.14, True, beam_width_rad=0.35)
    for m in (narrow, wide):
        m.observe([reading], pose=HOME, stamp_s=0.0)
    assert not narrow.limit(0.3, 0.0, pose=HOME, stamp_s=0.0).holding
    assert wide.limit(0.3, 0.0, pose=HOME, stamp_s=0.0).stopped


def test_bumpers_hold_the_motion_into_them():
    m = monitor(scan_timeout_s=0.0)
    m.bumpers((True, False, False, False))
    d = m.limit(0.2, 0.0, pose=HOME, stamp_s=0.0)
    assert d.stopped and d.action is Action.BUMPER
    assert m.limit(-0.2, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == -0.2
    m.bumpers((False, False, False, False))
    assert m.limit(0.2, 0.0, pose=HOME, stamp_s=0.0).linear_m_s == 0.2


def test_the_same_inputs_give_the_same_decisions():
    def run() -> list[float]:
        m = monitor()
        out = []
        for k in range(20):
            seen(m, (0.0, 1.5 - 0.07 * k), (0.4, 1.0), t=0.1 * k, pose=(0.03 * k, 0.0, 0.0))
            out.append(m.limit(0.5, 0.1, pose=(0.03 * k, 0.0, 0.0), stamp_s=0.1 * k).linear_m_s)
        return out

    assert run() == run()


def test_default_zones_are_simple_and_scale_with_the_radius():
    small, big = default_zones(0.19), default_zones(0.30)
    assert [z.name for z in small] == ["stop", "slow", "approach"]
    assert max(x for x, _ in big[0].polygon) > max(x for x, _ in small[0].polygon)
