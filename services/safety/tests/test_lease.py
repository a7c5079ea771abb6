import math

import pytest
from guia_safety.lease import Commanders, Lease, Settle


def test_a_lease_runs_out_once_unless_renewed() -> None:
    lease = Lease()
    lease.grant(0.25, now_s=10.0, holder="local_planner")
    assert lease.held and lease.expires_s == pytest.approx(10.25)
    assert not lease.check(10.2)
    assert lease.renew(10.2)
    assert not lease.check(10.4)  # renewed at 10.2: good until 10.45
    assert lease.check(10.46)
    assert not lease.held and lease.expired == 1
    assert not lease.check(11.0)  # once


def test_no_lease_never_runs_out_and_a_renewal_does_not_make_one() -> None:
    lease = Lease()
    assert not lease.renew(1.0)
    lease.grant(0.0, now_s=1.0)
    assert not lease.renew(2.0)
    assert not lease.check(100.0) and lease.expires_s == math.inf


def test_a_stale_renewal_does_not_take_the_lease_back() -> None:
    lease = Lease()
    lease.grant(0.3, now_s=5.0)
    lease.renew(4.0)
    assert lease.expires_s == pytest.approx(5.3)


def test_a_lease_that_is_not_a_duration_is_refused() -> None:
    lease = Lease()
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="lease_s"):
            lease.grant(bad, now_s=0.0)
    assert not lease.held


def test_a_commander_holds_the_base_only_after_it_was_seen() -> None:
    watch = Commanders(("local_planner", "brain"))
    assert not watch.vanished("brain") and not watch.holding
    assert not watch.appeared("brain")  # first seen, not "back"
    assert not watch.appeared("viewer")  # not watched
    assert watch.vanished("brain")
    assert watch.holding and watch.missing == ["brain"]
    assert watch.appeared("brain")  # back
    assert not watch.holding
    assert not watch.appeared("brain")  # already there


def test_a_batch_held_after_a_stop_goes_on_once_at_rest_long_enough() -> None:
    settle: Settle[str] = Settle(0.3)
    assert not settle.hold("a") and settle.observe(False, 0.0) is None  # not stopping
    settle.start()
    assert settle.hold("a") and settle.hold("b")  # the newest one waits
    assert settle.observe(True, 0.1) is None  # still braking
    assert settle.observe(False, 0.2) is None  # at rest from 0.2
    assert settle.observe(True, 0.3) is None  # moved again: the rest starts over
    assert settle.observe(False, 0.4) is None
    assert settle.observe(False, 0.7) == "b"
    assert not settle.active and settle.observe(False, 1.0) is None
