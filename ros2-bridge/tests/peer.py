"""An independent ROS 2 peer for the bridge's tests, on Eclipse Cyclone DDS (PyPI `cyclonedds`).

Subscribes to one topic as ROS 2 names it on DDS (topic `rt/<name>`, type
`<package>::msg::dds_::<Type>_`) — an armband's `sensor_msgs/msg/Imu` or reachcast's
`reachcast_msgs/msg/{Emg,Prediction,FsmStatus,RobotCommand}` — and prints the first message it
receives as one JSON line;
or publishes reachcast's `reachcast_msgs/msg/Command`s on one, reliably, each given as
KIND:TARGET[:AGE] and stamped with the wall clock (AGE seconds ago), in turn every 0.2 s until
SECONDS have passed.

    python peer.py DOMAIN imu|emg|prediction|fsm_status|robot_command TOPIC SECONDS
    python peer.py DOMAIN command TOPIC SECONDS KIND:TARGET[:AGE]...
"""

import json
import sys
import time
from dataclasses import dataclass

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint32, uint64
from cyclonedds.qos import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Imu(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header
    orientation: Quaternion
    orientation_covariance: array[float64, 9]
    angular_velocity: Vector3
    angular_velocity_covariance: array[float64, 9]
    linear_acceleration: Vector3
    linear_acceleration_covariance: array[float64, 9]


@dataclass
class Prediction(IdlStruct, typename="reachcast_msgs::msg::dds_::Prediction_"):
    header: Header
    stream: uint64
    seq: uint64
    p_motion: float64
    motion: bool
    posteriors: sequence[float64]
    classes: sequence[str]


@dataclass
class Emg(IdlStruct, typename="reachcast_msgs::msg::dds_::Emg_"):
    header: Header
    stream: uint64
    seq: uint64
    envelope: array[float64, 16]


@dataclass
class FsmStatus(IdlStruct, typename="reachcast_msgs::msg::dds_::FsmStatus_"):
    header: Header
    stream: uint64
    seq: uint64
    from_state: str
    to_state: str
    samples: uint32
    prediction: uint32
    ratio: float64


@dataclass
class RobotCommand(IdlStruct, typename="reachcast_msgs::msg::dds_::RobotCommand_"):
    header: Header
    stream: uint64
    seq: uint64
    kind: str
    target: uint32


@dataclass
class Command(IdlStruct, typename="reachcast_msgs::msg::dds_::Command_"):
    header: Header
    kind: str
    target: str


def imu(sample: Imu) -> dict:
    return {
        "frame_id": sample.header.frame_id,
        "sec": sample.header.stamp.sec,
        "nanosec": sample.header.stamp.nanosec,
        "angular_velocity": [
            sample.angular_velocity.x,
            sample.angular_velocity.y,
            sample.angular_velocity.z,
        ],
        "linear_acceleration": [
            sample.linear_acceleration.x,
            sample.linear_acceleration.y,
            sample.linear_acceleration.z,
        ],
        "orientation_covariance": list(sample.orientation_covariance),
    }


def prediction(sample: Prediction) -> dict:
    return {
        "frame_id": sample.header.frame_id,
        "sec": sample.header.stamp.sec,
        "stream": sample.stream,
        "seq": sample.seq,
        "p_motion": sample.p_motion,
        "motion": sample.motion,
        "posteriors": list(sample.posteriors),
        "classes": list(sample.classes),
    }


def emg(sample: Emg) -> dict:
    return {
        "frame_id": sample.header.frame_id,
        "stream": sample.stream,
        "seq": sample.seq,
        "envelope": list(sample.envelope),
    }


def fsm_status(sample: FsmStatus) -> dict:
    return {
        "frame_id": sample.header.frame_id,
        "stream": sample.stream,
        "seq": sample.seq,
        "from_state": sample.from_state,
        "to_state": sample.to_state,
        "samples": sample.samples,
        "prediction": sample.prediction,
        "ratio": sample.ratio,
    }


def robot_command(sample: RobotCommand) -> dict:
    return {
        "frame_id": sample.header.frame_id,
        "stream": sample.stream,
        "seq": sample.seq,
        "kind": sample.kind,
        "target": sample.target,
    }


KINDS = {
    "imu": (Imu, imu),
    "emg": (Emg, emg),
    "prediction": (Prediction, prediction),
    "fsm_status": (FsmStatus, fsm_status),
    "robot_command": (RobotCommand, robot_command),
}


def command(participant: DomainParticipant, name: str, seconds: float, asked: list) -> int:
    topic = Topic(participant, "rt/" + name, Command)
    writer = DataWriter(
        participant, topic, qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    )
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for kind_target in asked:
            kind, target, *age = kind_target.split(":")
            now = time.time_ns() - int(float(age[0] if age else 0) * 1e9)
            stamp = Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
            writer.write(Command(header=Header(stamp=stamp, frame_id=""), kind=kind, target=target))
            time.sleep(0.2)
    return 0


def main() -> int:
    domain, kind, name, seconds = int(sys.argv[1]), sys.argv[2], sys.argv[3], float(sys.argv[4])
    participant = DomainParticipant(domain)
    if kind == "command":
        return command(participant, name, seconds, sys.argv[5:])
    message, as_json = KINDS[kind]
    topic = Topic(participant, "rt/" + name, message)
    reader = DataReader(
        participant, topic, qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(10))
    )
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for sample in reader.take(N=1):
            print(json.dumps(as_json(sample)), flush=True)
            return 0
        time.sleep(0.01)
    print("no message", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
