"""ROS 2 wire checks without ROS: a `rosbags` typestore for ROS 2 Humble or Jazzy with the
project's formation_msgs (python/formation/msg/*.msg) registered, and DDS reader types for
the `cyclonedds` Python package that hand back a sample's raw CDR bytes (encapsulation
header included) instead of decoding them, so that rosbags decodes what the robot sent."""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

MSG_DIR = Path(__file__).resolve().parents[2] / "python" / "formation" / "msg"
STORES = (Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY)


@lru_cache(maxsize=None)
def typestore(store=Stores.ROS2_JAZZY):
    """rosbags' typestore for `store`, plus formation_msgs/msg/* from the .msg files."""
    ts = get_typestore(store)
    types = {}
    for p in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(p.read_text(), f"formation_msgs/msg/{p.stem}"))
    ts.register(types)
    return ts


class RawCdr(bytes):
    """A sample's CDR bytes (the reader sets `sample_info` on every sample it returns)."""


def raw_type(ros_type: str):
    """A cyclonedds topic type named as rmw_cyclonedds names `ros_type`
    ("nav_msgs/msg/Odometry" -> nav_msgs::msg::dds_::Odometry_) whose samples come back as
    the raw CDR bytes. The robot announces no type information, so the topics match by
    name, and `opaque`, the one field an IdlStruct needs, is never decoded: deserialize
    returns the bytes as they arrived."""
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import int32

    pkg, _, name = ros_type.split("/")
    typename = f"{pkg}::msg::dds_::{name}_"

    @dataclass
    class Raw(IdlStruct, typename=typename):
        opaque: int32 = 0

        @classmethod
        def deserialize(cls, data, has_header=True, use_version_2=None):
            return RawCdr(data)

    return Raw
