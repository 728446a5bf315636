"""Regenerates tools/reference/fixtures/rosbag/, small synthetic rosbag2 files (MCAP, profile `ros2`,
CDR messages, `ros2msg` schemas) laid out as the ROS 2 Iron Myo driver's topics are recorded, for
reachcast's reader of such recordings, and expected.json, what every message in them decodes to
as read back by the PyPI package mcap-ros2-support 0.6.0 (the independent reference).

The files are written with the PyPI package mcap 1.6.0 (`mcap.writer.Writer`, the writer
mcap-ros2-support's own `Writer` wraps, used directly so that channels are numbered in an order of
our choosing) and mcap-ros2-support's ROS 2 CDR encoder, and read back with
`mcap.reader.make_reader` and `mcap_ros2.decoder.DecoderFactory`:

- synthetic_deg45_zstd.mcap: zstd chunks, and a topic a reader must skip (/rosout, rcl_interfaces/msg/Log);
- synthetic_deg90_lz4.mcap: lz4 chunks, the RL channels numbered first;
- synthetic_deg135_plain.mcap: chunks without compression (rosbag2's default);
- wrong_schema.mcap: synthetic_deg135_plain.mcap with /RU_myo/imu carrying std_msgs/msg/String.

Schemas are embedded as rosbag2 writes them: the root type's .msg text, then for each dependency
(depth first, in alphabetical order at each level) a line of 80 `=`, `MSG: pkg/Name` and its text.
Units are the driver's (not SI): angular velocity in deg/s (steps of 1/16), linear acceleration in g
(steps of 1/2048), EMG in the int8 range widened to int16. IMU at ~50 Hz per band; EMG at 200 Hz per
band, arriving in pairs 10 ms apart (jittered by up to +-1 ms, now and then two pairs together);
log_time = publish_time = arrival, IMU header.stamp 0.1-10 ms before it. Every signal is a function
of the message's log_time, t in s since the file's start (2 s of recording in the compressed files,
1 s in the uncompressed ones, to keep them under 100 KB); e.g. RU's angular_velocity.x is
90 sin(2 pi 0.5 t) deg/s, its linear_acceleration.z 1 g, electrode e of its EMG
round(40 sin(2 pi 3 t + e pi/4) + noise) (`imu_values`, `emg_values`). expected.json holds, per
file, every message in file order (topic, log_time, publish_time and the decoded fields but the
covariances, which are checked to be all zero), the chunks' compression, the channel ids, schema
names and message counts by topic, and the file's size.

    pip install -r tools/reference/requirements.txt
    python3 tools/reference/generate_rosbag.py

It also writes the seeds of the `rosbag` fuzz target, fuzz/corpus/rosbag/, two 0.1 s files.
"""

import io
import json
import math
import pathlib
import random

import mcap
import mcap_ros2
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

OUT = pathlib.Path(__file__).parent / "fixtures" / "rosbag"

SEPARATOR = "=" * 80

# The .msg texts of ROS 2 Iron, comments included.
MSG = {
    "sensor_msgs/Imu": """\
# This is a message to hold data from an IMU (Inertial Measurement Unit)
#
# Accelerations should be in m/s^2 (not in g's), and rotational velocity should be in rad/sec
#
# If the covariance of the measurement is known, it should be filled in (if all you know is the
# variance of each measurement, e.g. from the datasheet, just put those along the diagonal)
# A covariance matrix of all zeros will be interpreted as "covariance unknown", and to use the
# data a covariance will have to be assumed or gotten from some other source
#
# If you have no estimate for one of the data elements (e.g. your IMU doesn't produce an
# orientation estimate), please set element 0 of the associated covariance matrix to -1
# If you are interpreting this message, please check for a value of -1 in the first element of each
# covariance matrix, and disregard the associated estimate.

std_msgs/Header header

geometry_msgs/Quaternion orientation
float64[9] orientation_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance # Row major about x, y, z axes

geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance # Row major x, y z
""",
    "std_msgs/Header": """\
# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
""",
    "builtin_interfaces/Time": """\
# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 10e9).
uint32 nanosec
""",
    "geometry_msgs/Quaternion": """\
# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1
""",
    "geometry_msgs/Vector3": """\
# This represents a vector in free space.

# This is semantically different than a point.
# A vector is always anchored at the origin.
# When a transform is applied to a vector, only the rotational component is applied.

float64 x
float64 y
float64 z
""",
    "ros_myo_interfaces/EmgArray": """\
# 8 EMG sensors arranged about the arm
int16[] data
""",
    "std_msgs/String": """\
# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

string data
""",
    "rcl_interfaces/Log": """\
##
## Severity level constants
##
## These logging levels follow the Python Standard
## https://docs.python.org/3/library/logging.html#logging-levels
## And are implemented in rcutils as well
## https://github.com/ros2/rcutils/blob/35f29850064e0c33a4063cbc947ebbfeada11dba/include/rcutils/logging.h#L164-L172
## This leaves space for other standard logging levels to be inserted in the middle in the future,
## as well as custom user defined levels.
## Since there are several other logging enumeration standard for different implementations,
## other logging implementations may need to provide level mappings to match their internal implementations.
##

# Debug is for pedantic information, which is useful when debugging issues.
byte DEBUG=10

# Info is the standard informational level and is used to report expected
# information.
byte INFO=20

# Warning is for information that may potentially cause issues or possibly unexpected
# behavior.
byte WARN=30

# Error is for information that this node cannot resolve.
byte ERROR=40

# Information about a impending node shutdown.
byte FATAL=50

##
## Fields
##

# Timestamp when this message was generated by the node.
builtin_interfaces/Time stamp

# Corresponding log level, see above definitions.
uint8 level

# The name representing the logger this message came from.
string name

# The full log message.
string msg

# The file the message came from.
string file

# The function the message came from.
string function

# The line in the file the message came from.
uint32 line
""",
}

# The message types each type's text names (pkg/Name), as rosbag2's message definition cache finds
# them.
DEPENDENCIES = {
    "sensor_msgs/Imu": ["geometry_msgs/Quaternion", "geometry_msgs/Vector3", "std_msgs/Header"],
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "rcl_interfaces/Log": ["builtin_interfaces/Time"],
}

# What rosbag2 (Iron) writes as a channel's metadata: the publisher's QoS (reliable, volatile,
# keep last 10), as YAML.
QOS = """\
- history: 1
  depth: 10
  reliability: 1
  durability: 2
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: 1
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""

IMU = "sensor_msgs/msg/Imu"
EMG = "ros_myo_interfaces/msg/EmgArray"
STRING = "std_msgs/msg/String"
LOG = "rcl_interfaces/msg/Log"

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}

# One entry per file: compression, the order in which channels are registered (their ids are 1, 2,
# ... in that order), the type of each topic, the seed, the start (ns since the Unix epoch) and the
# length of the recording. Channel ids differ between the H_ files for every topic.
FILES = [
    {
        "name": "synthetic_deg45_zstd.mcap",
        "compression": "zstd",
        "channels": [
            ("/RU_myo/imu", IMU),
            ("/RU_myo/emg", EMG),
            ("/RL_myo/imu", IMU),
            ("/RL_myo/emg", EMG),
            ("/rosout", LOG),
        ],
        "seed": 20261101,
        "start_ns": 1730390000_123456789,
        "seconds": 2.0,
    },
    {
        "name": "synthetic_deg90_lz4.mcap",
        "compression": "lz4",
        "channels": [
            ("/RL_myo/emg", EMG),
            ("/RL_myo/imu", IMU),
            ("/RU_myo/emg", EMG),
            ("/RU_myo/imu", IMU),
        ],
        "seed": 20261102,
        "start_ns": 1730390600_987654321,
        "seconds": 2.0,
    },
    {
        "name": "synthetic_deg135_plain.mcap",
        "compression": "",
        "channels": [
            ("/RU_myo/emg", EMG),
            ("/RL_myo/emg", EMG),
            ("/RU_myo/imu", IMU),
            ("/RL_myo/imu", IMU),
        ],
        "seed": 20261103,
        "start_ns": 1730391200_000500000,
        "seconds": 1.0,
    },
    {
        "name": "wrong_schema.mcap",
        "compression": "",
        "channels": [
            ("/RU_myo/emg", EMG),
            ("/RL_myo/emg", EMG),
            ("/RU_myo/imu", STRING),
            ("/RL_myo/imu", IMU),
        ],
        "seed": 20261103,
        "start_ns": 1730391200_000500000,
        "seconds": 1.0,
    },
]

# Seeds of the `rosbag` fuzz target: a tenth of a second, compressed and not, small enough for
# libFuzzer to mutate quickly.
FUZZ_SEEDS = [
    dict(FILES[0], name="seed_zstd.mcap", seconds=0.1),
    dict(FILES[2], name="seed_plain.mcap", seconds=0.1),
]
FUZZ_CORPUS = pathlib.Path(__file__).parents[2] / "fuzz" / "corpus" / "rosbag"

CHUNK_SIZE = 16 * 1024  # bytes of records per chunk before compression: a few chunks per file


def short(datatype):
    """sensor_msgs/msg/Imu -> sensor_msgs/Imu, as `MSG:` lines and .msg texts name types."""
    package, _, name = datatype.split("/")
    return f"{package}/{name}"


def schema_text(datatype):
    """The schema text rosbag2 embeds for datatype (pkg/msg/Name)."""
    root = short(datatype)
    text = MSG[root]
    seen = set()

    def append(deps):
        nonlocal text
        for dep in sorted(deps):
            if dep in seen:
                continue
            seen.add(dep)
            text += f"\n{SEPARATOR}\nMSG: {dep}\n{MSG[dep]}"
            append(DEPENDENCIES.get(dep, []))

    append(DEPENDENCIES.get(root, []))
    return text


def quantise(value, step):
    return round(value / step) * step


def imu_values(band, t):
    """Orientation (x, y, z, w), angular velocity (deg/s) and linear acceleration (g) at t."""
    w = 2 * math.pi
    if band == "RU":
        half = math.pi / 12 * math.sin(w * 0.5 * t)  # about z, +-30 deg
        orientation = (0.0, 0.0, math.sin(half), math.cos(half))
        gyro = (90 * math.sin(w * 0.5 * t), 30 * math.cos(w * 0.5 * t), 0.0)
        acc = (0.25 * math.sin(w * 1.0 * t), 0.0, 1.0)
    else:
        half = math.pi / 8 * math.sin(w * 0.25 * t)  # about x, +-45 deg
        orientation = (math.sin(half), 0.0, 0.0, math.cos(half))
        gyro = (-45 * math.sin(w * 0.5 * t), 0.0, 20 * math.sin(w * 1.0 * t))
        acc = (0.0, 0.5 * math.sin(w * 0.5 * t), 1.0)
    gyro = tuple(quantise(v, 1 / 16) for v in gyro)
    acc = tuple(quantise(v, 1 / 2048) for v in acc)
    return orientation, gyro, acc


def emg_values(band, t, rng):
    """The 8 electrodes at t: a sine each, phase shifted by electrode * pi/4, plus noise."""
    amplitude, frequency = (40, 3.0) if band == "RU" else (25, 2.0)
    values = []
    for electrode in range(8):
        v = amplitude * math.sin(2 * math.pi * frequency * t + electrode * math.pi / 4)
        v = round(v + rng.gauss(0, 1.5))
        values.append(max(-128, min(127, v)))
    return values


def stamp(ns):
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def imu_times(rng, start_ns, seconds, phase_ms):
    """Arrival times of a band's IMU messages: every 20 ms, jittered by up to +-1 ms."""
    times = []
    k = 0
    while True:
        nominal = (phase_ms + 20 * k) * 1e-3
        if nominal >= seconds:
            return times
        times.append(start_ns + round((nominal + rng.uniform(-1e-3, 1e-3)) * 1e9))
        k += 1


def emg_times(rng, start_ns, seconds, phase_ms):
    """Arrival times of a band's EMG messages: a pair (~0.02 ms apart) every 10 ms, jittered by up
    to +-1 ms; about one pair in 6 is held back and arrives with the next (4 within ~1 ms)."""
    times = []
    pairs = int(seconds * 100)
    k = 0
    while k < pairs:
        nominal = (phase_ms + 10 * k) * 1e-3
        if nominal >= seconds:
            break
        arrival = start_ns + round((nominal + rng.uniform(-1e-3, 1e-3)) * 1e9)
        count = 2
        if k + 1 < pairs and (phase_ms + 10 * (k + 1)) * 1e-3 < seconds and rng.random() < 1 / 6:
            # pair k is late: it arrives together with pair k + 1
            arrival += 10_000_000
            count = 4
            k += 1
        for _ in range(count):
            times.append(arrival)
            arrival += rng.randrange(15_000, 25_000)
        k += 1
    return times


def events(spec):
    """The messages of a file in arrival order: (log_time, topic, message)."""
    rng = random.Random(spec["seed"])
    start, seconds = spec["start_ns"], spec["seconds"]
    out = []
    for band, imu_phase, emg_phase in [("RU", 3, 1), ("RL", 11, 6)]:
        for t in imu_times(rng, start, seconds, imu_phase):
            orientation, gyro, acc = imu_values(band, (t - start) * 1e-9)
            header_stamp = t - rng.randrange(100_000, 10_000_000)
            message = {
                "header": {"stamp": stamp(header_stamp), "frame_id": f"{band}_myo"},
                "orientation": dict(zip("xyzw", orientation)),
                "orientation_covariance": [0.0] * 9,
                "angular_velocity": dict(zip("xyz", gyro)),
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": dict(zip("xyz", acc)),
                "linear_acceleration_covariance": [0.0] * 9,
            }
            out.append((t, f"/{band}_myo/imu", message))
        for t in emg_times(rng, start, seconds, emg_phase):
            out.append((t, f"/{band}_myo/emg", {"data": emg_values(band, (t - start) * 1e-9, rng)}))
    topics = dict(spec["channels"])
    if "/rosout" in topics:
        lines = [
            (500_000, "Connected to Myo RU_myo (firmware 1.5.1970)"),
            (700_000, "Connected to Myo RL_myo (firmware 1.5.1970)"),
            (int(seconds * 0.6e9), "Publishing IMU at 50 Hz and EMG at 200 Hz"),
        ]
        for offset, text in lines:
            t = start + offset
            message = {
                "stamp": stamp(t - 40_000),
                "level": 20,
                "name": "myo_driver",
                "msg": text,
                "file": "/opt/ros/iron/lib/python3.10/site-packages/ros_myo/myo_driver.py",
                "function": "connect" if "Connected" in text else "start_streaming",
                "line": 118 if "Connected" in text else 164,
            }
            out.append((t, "/rosout", message))
    for i, (t, topic, message) in enumerate(out):
        if topics[topic] == STRING:
            out[i] = (t, topic, {"data": "not an Imu"})
    out.sort(key=lambda e: e[0])  # stable: ties keep the order above
    return out


def write(spec, path):
    writer = Writer(
        str(path),
        chunk_size=CHUNK_SIZE,
        compression=COMPRESSION[spec["compression"]],
    )
    writer.start(
        profile="ros2",
        library=f"mcap-python {mcap.__version__}, mcap-ros2-support {mcap_ros2.__version__}",
    )
    schemas, encoders, channels = {}, {}, {}
    for topic, datatype in spec["channels"]:
        if datatype not in schemas:
            text = schema_text(datatype)
            schemas[datatype] = writer.register_schema(datatype, "ros2msg", text.encode())
            encoders[datatype] = serialize_dynamic(datatype, text)[datatype]
        channels[topic] = (
            writer.register_channel(
                topic, "cdr", schemas[datatype], metadata={"offered_qos_profiles": QOS}
            ),
            encoders[datatype],
        )
    writer.add_metadata("rosbag2", {"ROS_DISTRO": "iron"})
    for t, topic, message in events(spec):
        channel_id, encode = channels[topic]
        writer.add_message(channel_id, log_time=t, publish_time=t, sequence=0, data=encode(message))
    writer.finish()


def fields(schema_name, decoded):
    """The decoded values a reader is checked against."""
    if schema_name == IMU:
        assert list(decoded.orientation_covariance) == [0.0] * 9
        assert list(decoded.angular_velocity_covariance) == [0.0] * 9
        assert list(decoded.linear_acceleration_covariance) == [0.0] * 9
        h, q = decoded.header, decoded.orientation
        v, a = decoded.angular_velocity, decoded.linear_acceleration
        return {
            "header": {
                "stamp": {"sec": h.stamp.sec, "nanosec": h.stamp.nanosec},
                "frame_id": h.frame_id,
            },
            "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w},
            "angular_velocity": {"x": v.x, "y": v.y, "z": v.z},
            "linear_acceleration": {"x": a.x, "y": a.y, "z": a.z},
        }
    if schema_name == EMG:
        data = [int(x) for x in decoded.data]
        assert len(data) == 8 and all(-128 <= x <= 127 for x in data)
        return {"data": data}
    if schema_name == STRING:
        return {"data": decoded.data}
    if schema_name == LOG:
        return {
            "stamp": {"sec": decoded.stamp.sec, "nanosec": decoded.stamp.nanosec},
            "level": decoded.level,
            "name": decoded.name,
            "msg": decoded.msg,
            "file": decoded.file,
            "function": decoded.function,
            "line": decoded.line,
        }
    raise ValueError(schema_name)


def read_back(spec, path):
    """What mcap-ros2-support reads in path, checked against what was meant to be written."""
    raw = path.read_bytes()
    reader = make_reader(io.BytesIO(raw), decoder_factories=[DecoderFactory()])
    header = reader.get_header()
    assert header.profile == "ros2", header
    summary = reader.get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    names = [(t, summary.schemas[channels[t].schema_id].name) for t, _ in spec["channels"]]
    assert names == spec["channels"], names
    assert all(c.message_index_offsets for c in summary.chunk_indexes), "no message indexes"
    assert [channels[t].id for t, _ in spec["channels"]] == list(range(1, len(channels) + 1))
    for topic, datatype in spec["channels"]:
        schema = summary.schemas[channels[topic].schema_id]
        assert schema.encoding == "ros2msg" and channels[topic].message_encoding == "cdr"
        assert schema.data.decode() == schema_text(datatype)
    metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    assert metadata == [("rosbag2", {"ROS_DISTRO": "iron"})], metadata

    # The chunks' compression, from the chunk records themselves and from the summary's index.
    records = StreamReader(io.BytesIO(raw), emit_chunks=True).records
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert chunks and {c.compression for c in chunks} == {spec["compression"]}, path
    assert [c.compression for c in summary.chunk_indexes] == [c.compression for c in chunks]
    if spec["compression"]:
        assert all(c.compressed_size < c.uncompressed_size for c in summary.chunk_indexes)
    else:
        assert all(c.compressed_size == c.uncompressed_size for c in summary.chunk_indexes)

    messages = []
    for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        messages.append(
            {
                "topic": channel.topic,
                "log_time": message.log_time,
                "publish_time": message.publish_time,
                "fields": fields(schema.name, decoded),
            }
        )
    # File order: the same as a linear read of the file, and as written.
    linear = NonSeekingReader(io.BytesIO(raw)).iter_messages(log_time_order=False)
    assert [(c.topic, m.log_time) for _, c, m in linear] == [
        (m["topic"], m["log_time"]) for m in messages
    ]
    written = events(spec)
    read = [(m["topic"], m["log_time"]) for m in messages]
    assert [(topic, t) for t, topic, _ in written] == read
    counts = {t: sum(1 for m in messages if m["topic"] == t) for t, _ in spec["channels"]}
    stats = summary.statistics.channel_message_counts
    assert counts == {t: stats[channels[t].id] for t, _ in spec["channels"]}, (counts, stats)
    assert summary.statistics.message_count == len(messages)
    return {
        "compression": spec["compression"],
        "chunks": len(chunks),
        "size_bytes": len(raw),
        "profile": header.profile,
        "metadata": {name: data for name, data in metadata},
        "channel_ids": {t: channels[t].id for t, _ in spec["channels"]},
        "schemas": {t: summary.schemas[channels[t].schema_id].name for t, _ in spec["channels"]},
        "message_counts": counts,
        "messages": messages,
    }


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    files = {}
    for spec in FILES:
        path = OUT / spec["name"]
        write(spec, path)
        files[spec["name"]] = read_back(spec, path)
        size = files[spec["name"]]["size_bytes"]
        assert size < 100_000, (path, size)
        print(f"wrote {path} ({size} bytes, {files[spec['name']]['chunks']} chunks)")
    FUZZ_CORPUS.mkdir(parents=True, exist_ok=True)
    for spec in FUZZ_SEEDS:
        path = FUZZ_CORPUS / spec["name"]
        write(spec, path)
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    out = OUT / "expected.json"
    out.write_text(
        json.dumps(
            {
                "generator": f"mcap {mcap.__version__}, mcap-ros2-support {mcap_ros2.__version__}",
                "files": files,
            },
            separators=(",", ":"),
        )
        + "\n"
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
