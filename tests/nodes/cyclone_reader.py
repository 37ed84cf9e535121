"""An independent DDS participant (Eclipse Cyclone DDS, not rclpy) that reads a platoon state topic.

    python -m tests.nodes.cyclone_reader TOPIC COUNT TIMEOUT

Prints each sample as a JSON line. The types are declared here from the ROS 2
interface definitions, with the DDS names rosidl gives them
(``platoon_msgs::msg::dds_::VehicleState_`` on ``rt/<topic>``); nothing of ROS is imported.
"""

# no `from __future__ import annotations`: cyclonedds reads the field types from the annotations at run time
import json
import os
import sys
import time
from dataclasses import asdict, dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, uint8, uint32, uint64
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

#: Loopback only, unicast discovery: Fast DDS with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST does the same.
CONFIG = (
    '<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces>'
    '<AllowMulticast>false</AllowMulticast></General><Discovery><Peers><Peer address="127.0.0.1"/></Peers>'
    "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex></Discovery>"
    # Cyclone refuses Fast DDS's XTypes type object of a fixed-size array (VehicleState's tag: "ddsi_xt_type_init_impl
    # with invalid type object", ros2/rmw_cyclonedds#535) and then never matches; its option for such peers matches by
    # type name instead (1.15: eProsima's vendor ID)
    "<Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation></Compatibility></Domain></CycloneDDS>"
)


@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
class VehicleState_(IdlStruct, typename="platoon_msgs::msg::dds_::VehicleState_"):
    header: Header_
    run_id: str
    index: uint32
    step: uint64
    position: float64
    velocity: float64
    acceleration: float64
    control_force: float64
    disturbance: float64
    spacing_error: float64
    link_age: float64
    law_in_use: uint32
    tag: array[uint8, 16]  # type: ignore[valid-type]


def main() -> int:
    topic_name, count, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    os.environ.setdefault("CYCLONEDDS_URI", CONFIG)
    participant = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    topic = Topic(participant, "rt" + topic_name, VehicleState_)
    reader = DataReader(
        participant, topic, qos=Qos(Policy.Reliability.Reliable(max_blocking_time=1_000_000_000), Policy.Durability.Volatile)
    )
    received = 0
    deadline = time.monotonic() + timeout
    while received < count and time.monotonic() < deadline:
        for sample in reader.take(N=count):
            print(json.dumps(asdict(sample), default=list), flush=True)  # the tag: its 16 bytes as numbers
            received += 1
        time.sleep(0.02)
    return 0 if received >= count else 1


if __name__ == "__main__":
    sys.exit(main())
