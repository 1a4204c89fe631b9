"""A hostile DDS participant for the robot tests, run as its own process:

    python dds_hostile_peer.py DOMAIN TOPIC TYPE_NAME SECONDS --role announce|ask

`announce`: a reliable, transient-local writer and reader on TOPIC whose type has the ROS
type name TYPE_NAME but another definition (a Header and a sequence, and variants), and
one sample written. `ask`: a reader with the real ROS type on TOPIC, so that this
participant's library asks the announcing one for its type; the reply goes to every
participant of the domain, the robot too. Either way it stays for SECONDS.
CYCLONEDDS_URI comes from the environment."""
import argparse
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
from cyclonedds.idl.types import float64, sequence, uint8
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros2_types import Header_, Twist_, TwistStamped_

QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
          Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


def hostile_types(type_name):
    """Definitions that share the ROS type name and differ from it."""
    @dataclass
    @final
    class Blob(IdlStruct, typename=type_name):
        header: Header_ = field(default_factory=Header_)
        blob: sequence[uint8] = field(default_factory=list)

    @dataclass
    @final
    class Nested(IdlStruct, typename=type_name):
        values: sequence[sequence[float64]] = field(default_factory=list)
        name: str = ""

    return [Blob(blob=[1, 2, 3]), Nested(values=[[1.0], [2.0, 3.0]], name="x")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("domain", type=int)
    ap.add_argument("topic")
    ap.add_argument("type_name")
    ap.add_argument("seconds", type=float)
    ap.add_argument("--role", choices=["announce", "ask"], default="announce")
    ap.add_argument("--variant", type=int, default=0)
    a = ap.parse_args()
    dp = DomainParticipant(a.domain)
    keep = []
    if a.role == "announce":
        sample = hostile_types(a.type_name)[a.variant]
        topic = Topic(dp, a.topic, type(sample))
        writer = DataWriter(dp, topic, qos=QOS)
        keep += [writer, DataReader(dp, topic, qos=QOS)]
        writer.write(sample)
    else:
        real = TwistStamped_ if a.type_name.endswith("TwistStamped_") else Twist_
        keep.append(DataReader(dp, Topic(dp, a.topic, real), qos=QOS))
    print("ready", flush=True)
    time.sleep(a.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
