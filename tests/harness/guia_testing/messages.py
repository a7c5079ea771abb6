"""Every message of proto/ and a filler that sets every field to a non-default value."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator

from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import Message

PACKAGES = ["common", "base", "map", "nav", "brain", "sound", "timer", "sim", "localizer"]


def all_message_types() -> list[type[Message]]:
    """Every top-level message class of the generated `guia.<pkg>.v1` modules."""
    types: list[type[Message]] = []
    for pkg in PACKAGES:
        module_pkg = importlib.import_module(f"guia.{pkg}.v1")
        for info in pkgutil.iter_modules(module_pkg.__path__):
            if info.name.endswith("_pb2"):
                module = importlib.import_module(f"guia.{pkg}.v1.{info.name}")
                for desc in module.DESCRIPTOR.message_types_by_name.values():
                    types.append(getattr(module, desc.name))
    return sorted(types, key=lambda t: t.DESCRIPTOR.full_name)


def _value(field: FieldDescriptor, depth: int, salt: int):  # type: ignore[no-untyped-def]
    n = field.number + salt
    t = field.type
    if t in (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT):
        return 0.5 + n
    if t == FieldDescriptor.TYPE_BOOL:
        return True
    if t == FieldDescriptor.TYPE_STRING:
        return f"{field.name}-{n}"
    if t == FieldDescriptor.TYPE_BYTES:
        return bytes([1, 2, n % 256])
    if t == FieldDescriptor.TYPE_ENUM:
        return field.enum_type.values[-1].number
    if t in (
        FieldDescriptor.TYPE_INT32,
        FieldDescriptor.TYPE_SINT32,
        FieldDescriptor.TYPE_SFIXED32,
    ):
        return -(n + 7)
    return n + 7  # unsigned and 64-bit ints


def fill(msg: Message, *, depth: int = 0, oneof_choice: int = 0) -> Message:
    """Set every field (the `oneof_choice`-th member of each oneof) to a non-default value."""
    desc: Descriptor = msg.DESCRIPTOR
    for field in desc.fields:
        oneof = field.containing_oneof
        if oneof is not None and oneof.fields.index(field) != oneof_choice % len(oneof.fields):
            continue
        is_repeated = field.is_repeated
        if field.type == FieldDescriptor.TYPE_MESSAGE:
            if depth > 3:
                continue
            if is_repeated:
                for _ in range(2):
                    fill(getattr(msg, field.name).add(), depth=depth + 1)
            else:
                fill(getattr(msg, field.name), depth=depth + 1)
        elif is_repeated:
            getattr(msg, field.name).extend([_value(field, depth, 0), _value(field, depth, 1)])
        else:
            setattr(msg, field.name, _value(field, depth, 0))
    return msg


def samples(msg_type: type[Message]) -> Iterator[Message]:
    """One filled message per oneof member (just one when there is no oneof)."""
    desc = msg_type.DESCRIPTOR
    widest = max((len(o.fields) for o in desc.oneofs), default=1)
    for choice in range(widest):
        yield fill(msg_type(), oneof_choice=choice)


def differences(a: Message, b: Message, prefix: str = "") -> list[str]:
    """Field paths where `a` and `b` differ."""
    out = []
    for field in a.DESCRIPTOR.fields:
        va, vb = getattr(a, field.name), getattr(b, field.name)
        if field.type == FieldDescriptor.TYPE_MESSAGE and not hasattr(va, "__len__"):
            out += differences(va, vb, f"{prefix}{field.name}.")
        elif va != vb:
            out.append(f"{prefix}{field.name}: {va!r} != {vb!r}")
    return out


def localized(
    x_m: float,
    y_m: float,
    yaw_rad: float = 0.0,
    *,
    odom: tuple[float, float, float] | None = None,
    mode: str = "tracking",
    stamp_s: float = 0.0,
) -> Message:
    """A `localizer/pose` of a robot at (x, y, yaw) on the map; its odometry pose
    is `odom` (by default the same: odom frame = map frame)."""
    from guia.common.v1 import common_pb2
    from guia.localizer.v1 import localizer_pb2

    ox, oy, oyaw = odom if odom is not None else (x_m, y_m, yaw_rad)
    mode_value = localizer_pb2.LocalizerMode.Value("LOCALIZER_MODE_" + mode.upper())
    return localizer_pb2.LocalizedPose(
        pose=common_pb2.Pose2D(x_m=x_m, y_m=y_m, yaw_rad=yaw_rad, stamp_s=stamp_s, frame="map"),
        odom=common_pb2.Pose2D(x_m=ox, y_m=oy, yaw_rad=oyaw, stamp_s=stamp_s, frame="odom"),
        covariance=[1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4],
        mode=mode_value,
        stamp_s=stamp_s,
    )
