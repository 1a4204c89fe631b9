"""ROS 2 messages as they are on the DDS wire (rmw_cyclonedds naming: module pkg::msg::dds_,
struct names with a trailing underscore), for the SIL world's `cyclonedds` participant:
the clock it publishes, the camera images, and the robots' commands it reads. Field order
and types follow the .msg files, as apps/idl/RosMsgs.idl does for the robot."""

# No `from __future__ import annotations`: cyclonedds resolves the field types at class
# creation and cannot from strings.
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
from cyclonedds.idl._machinery import BytesMachine
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32


@dataclass
@final
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0

    @staticmethod
    def from_ns(ns: int):
        return Time_(int(ns // 1_000_000_000), int(ns % 1_000_000_000))

    def to_ns(self) -> int:
        return int(self.sec) * 1_000_000_000 + int(self.nanosec)


@dataclass
@final
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""


@dataclass
@final
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time_ = field(default_factory=Time_)


@dataclass
@final
class Image_(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header_ = field(default_factory=Header_)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = "bgr8"
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = b""   #: uint8[]: give bytes (see fast_image_data below)


@dataclass
@final
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
@final
class Twist_(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3_ = field(default_factory=Vector3_)
    angular: Vector3_ = field(default_factory=Vector3_)


@dataclass
@final
class TwistStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header_ = field(default_factory=Header_)
    twist: Twist_ = field(default_factory=Twist_)


def fast_image_data() -> None:
    """Writes Image_.data as one block of bytes. cyclonedds packs a sequence<uint8> element
    by element (about 0.5 s per VGA frame here); its machine for `bytes` writes the same
    CDR (a u32 length, then the bytes) with one copy, but `bytes` has no XTypes type
    object, so the field stays a sequence<uint8> for discovery and only its serializer is
    swapped (cyclonedds internals: checked with cyclonedds 11.0.1)."""
    idl = Image_.__idl__
    idl.populate()
    for machine in (idl.v1_machine, idl.v2_machine):
        members = getattr(machine, "members_machines", None)
        if members is None or "data" not in members:
            raise RuntimeError("formation.sil.ros_types: this cyclonedds version builds Image_ "
                               "differently; the fast image path needs updating")
        members["data"] = BytesMachine()


fast_image_data()
