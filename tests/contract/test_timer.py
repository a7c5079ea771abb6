"""guia-timer as a black box: requests in, alarms on the requester's key, on the mesh clock."""

import time

import pytest
from guia.common.v1.common_pb2 import Clock, Incident
from guia.timer.v1.timer_pb2 import TimerAlarm, TimerCancel, TimerRequest


def request(probe, timer_id, period_s, count, reply_key="brain/alarm", requester="brain"):
    probe.publish(
        "timer/request",
        TimerRequest(
            timer_id=timer_id,
            requester=requester,
            period_s=period_s,
            count=count,
            reply_key=reply_key,
        ),
    )


def test_after_every_and_n_times_reply_on_the_requesters_key(service, probe):
    service("guia-timer")
    alarms = probe.collect("brain/alarm", TimerAlarm)
    other = probe.collect("console/alarm", TimerAlarm)
    t0 = time.monotonic()
    request(probe, "once", 0.3, 1)
    request(probe, "thrice", 0.1, 3, reply_key="console/alarm", requester="console")
    first = alarms.wait(lambda a: a.timer_id == "once", timeout_s=3.0)
    waited = alarms.stamps[alarms.messages.index(first)] - t0
    assert first.fire_index == 1 and first.last
    assert 0.25 <= waited < 1.0
    three = other.wait_count(3, timeout_s=3.0)
    assert [a.fire_index for a in three] == [1, 2, 3] and three[-1].last
    time.sleep(0.3)
    assert len(other) == 3 and len(alarms) == 1  # nothing more, nothing on the wrong key


def test_every_until_cancelled(service, probe):
    service("guia-timer")
    alarms = probe.collect("brain/alarm", TimerAlarm)
    request(probe, "tick", 0.05, 0)
    alarms.wait_count(5, timeout_s=3.0)
    probe.publish("timer/cancel", TimerCancel(timer_id="tick", requester="brain"))
    time.sleep(0.2)
    n = len(alarms)
    time.sleep(0.3)
    assert len(alarms) == n
    assert all(not a.last for a in alarms.messages)


def test_replacing_a_timer_keeps_only_the_new_one(service, probe):
    service("guia-timer")
    alarms = probe.collect("brain/alarm", TimerAlarm)
    request(probe, "w", 0.2, 1)
    request(probe, "w", 0.6, 1)
    alarms.wait(timeout_s=3.0)
    time.sleep(0.4)
    assert len(alarms) == 1


def test_bad_request_is_an_incident_not_a_crash(service, probe):
    svc = service("guia-timer")
    incidents = probe.collect("incidents", Incident)
    request(probe, "bad", -1.0, 1)
    inc = incidents.wait(lambda i: i.source == "timer", timeout_s=3.0)
    assert inc.kind == "timer_bad_request" and "period_s must be > 0" in inc.detail
    assert inc.error.code == 501
    probe.publish_raw("timer/request", b"\xff\xff not protobuf")
    alarms = probe.collect("brain/alarm", TimerAlarm)
    request(probe, "good", 0.05, 1)
    alarms.wait(timeout_s=3.0)
    assert svc.running


@pytest.mark.parametrize("rate", [10.0])
def test_follows_the_sim_clock(service, probe, rate):
    """An alarm after 2 s of sim time at 10x comes after about 0.2 s of wall time."""
    service("guia-timer", clock="sim", wait_alive=True)
    alarms = probe.collect("brain/alarm", TimerAlarm)
    probe.publish("clock", Clock(sim_time_s=100.0, rate=rate, seq=1))
    time.sleep(0.1)
    t0 = time.monotonic()
    request(probe, "sim", 2.0, 1)
    alarm = alarms.wait(timeout_s=3.0)
    wall = time.monotonic() - t0
    assert 0.1 < wall < 1.0
    assert alarm.stamp_s == pytest.approx(100.0 + 0.1 * rate + 2.0, abs=0.5)
