"""Every message crosses Python -> Rust -> Python through the mesh, field by field.

The Rust echo (`guia-mesh-echo`) decodes each sample into its prost type and
encodes it again; any field one side does not know is lost on the way and
fails the comparison, so a proto change that one side does not follow fails.
"""

from __future__ import annotations

import pytest
from guia_testing.messages import all_message_types, differences, samples

TYPES = all_message_types()


def test_every_package_has_messages():
    names = {t.DESCRIPTOR.full_name for t in TYPES}
    for expected in (
        "guia.common.v1.Pose2D",
        "guia.base.v1.SetpointBatch",
        "guia.map.v1.Grid",
        "guia.nav.v1.PlanResult",
        "guia.brain.v1.Command",
        "guia.sound.v1.SoundDuration",
        "guia.timer.v1.TimerRequest",
        "guia.sim.v1.SimControl",
    ):
        assert expected in names
    assert len(names) >= 60


def test_filler_sets_every_field():
    for t in TYPES:
        msg = next(samples(t))
        unset = []
        for f in t.DESCRIPTOR.fields:
            value = getattr(msg, f.name)
            if f.is_repeated:
                if len(value) != 2:
                    unset.append(f.name)
            elif (
                f.containing_oneof is None and f.type != f.TYPE_MESSAGE and value == f.default_value
            ):
                unset.append(f.name)
        assert not unset, f"{t.DESCRIPTOR.full_name}: filler left {unset} at default"


@pytest.fixture
def echo(service):
    return service("guia-mesh-echo", alive_name="mesh_echo")


def test_every_message_roundtrips_through_rust(echo, probe):
    failures = []
    for t in TYPES:
        name = t.DESCRIPTOR.full_name
        pongs = probe.collect(f"roundtrip/{name}/pong", t)
        sent = list(samples(t))
        for msg in sent:
            probe.publish(f"roundtrip/{name}/ping", msg)
        try:
            got = pongs.wait_count(len(sent), timeout_s=5)
        except AssertionError as exc:
            failures.append(f"{name}: {exc}")
            continue
        for want, have in zip(sent, got, strict=False):
            diff = differences(want, have)
            if diff or want != have:
                failures.append(f"{name}: {diff or 'bytes differ'}")
    assert not failures, "\n".join(failures)
