"""The message types of a recording: ROS 2 Humble's standard messages, formation_msgs
(``python/formation/msg/*.msg``) and foxglove_msgs (``record/msg/foxglove_msgs/*.msg``,
written from Foxglove's documented schemas), in one rosbags typestore.

A recording's schemas are ``ros2msg`` text as ROS 2 bags store them: the type's own
.msg text, then each dependency after a line of 80 ``=`` and ``MSG: pkg/Type``.
"""

from __future__ import annotations

import functools
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent
#: formation_msgs .msg files (they ship in the wheel).
FORMATION_MSG_DIR = PACKAGE_DIR / "msg"
#: foxglove_msgs .msg files for the 3D scene.
FOXGLOVE_MSG_DIR = Path(__file__).resolve().parent / "msg" / "foxglove_msgs"


def _msg_files(directory: Path, package: str) -> dict[str, str]:
    return {f"{package}/msg/{p.stem}": p.read_text() for p in sorted(directory.glob("*.msg"))}


@functools.lru_cache(maxsize=1)
def typestore():
    """The rosbags typestore with every type a recording uses (built once)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: PLC0415

    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for directory, package in ((FOXGLOVE_MSG_DIR, "foxglove_msgs"), (FORMATION_MSG_DIR, "formation_msgs")):
        for name, text in _msg_files(directory, package).items():
            types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


@functools.lru_cache(maxsize=None)
def schema_text(typename: str) -> bytes:
    """The ros2msg schema of ``typename`` (e.g. "geometry_msgs/msg/TwistStamped")."""
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    return text.encode()


def msg(typename: str):
    """The message class of ``typename``."""
    return typestore().types[typename]


def serialize(message, typename: str) -> bytes:
    """CDR (little endian, with its 4-byte encapsulation header) of one message."""
    return bytes(typestore().serialize_cdr(message, typename))


def deserialize(data: bytes, typename: str):
    return typestore().deserialize_cdr(data, typename)
