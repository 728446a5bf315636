"""Reads an MCAP file with the PyPI packages mcap 1.6.0 and mcap-ros2-support 0.6.0, independent of
reachcast's own reader, and prints it as JSON: the header's profile and library, the metadata
records, and per topic its schema name, schema encoding, message encoding and every message in log
time order, decoded from the schema embedded in the file (`mcap_ros2.decoder.DecoderFactory`) into
plain fields, with its log time, publish time and sequence number. The messages are read through
the file's summary and chunk indexes (the seeking reader, as Foxglove opens a file), and counted
again by a reader that walks the data section from the start (`linear_messages`), both checking
chunk CRCs.

    python3 tools/reference/read_mcap.py FILE.mcap

The tests of `reachcast export --format mcap` (ros2-bridge/tests/bag.rs) hold what reachcast
writes to what this prints. The reader checks chunk CRCs, so a damaged file fails here too.
"""

import json
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory


def plain(value):
    """A decoded ROS 2 message (or a field of one) as JSON values."""
    if hasattr(value, "__slots__"):
        return {slot: plain(getattr(value, slot)) for slot in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    return value


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        out = {
            "profile": header.profile,
            "library": header.library,
            "metadata": {m.name: dict(m.metadata) for m in reader.iter_metadata()},
            "topics": {},
        }
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            topic = out["topics"].setdefault(
                channel.topic,
                {
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "messages": [],
                },
            )
            topic["messages"].append(
                {
                    "log_time": message.log_time,
                    "publish_time": message.publish_time,
                    "sequence": message.sequence,
                    "fields": plain(decoded),
                }
            )
    with open(path, "rb") as f:
        linear = NonSeekingReader(f, validate_crcs=True)
        out["linear_messages"] = sum(1 for _ in linear.iter_messages())
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
