"""Strict reads of a bag with the readers ROS users have: rosbags' AnyReader (every connection's type hash checked
against the one it computes from the stored definition, every message deserialised) and mcap-ros2-support (every
message decoded from its schema). Any warning they raise, or any warning they log, fails the read."""
import logging
import re
import warnings
from pathlib import Path

import yaml

# mcap-ros2-support 0.6 vendors a rosidl parser that accepts only `^[A-Z][A-Za-z0-9]*$` (plus the service and
# action suffixes it knows) as a root type name, so it refuses `Drop_FeedbackMessage` by name, before it looks at
# the text. Those messages are deserialised by rosbags instead; everything else must decode in both.
_MCAP_ROS2_NAME = re.compile(r"[A-Z][A-Za-z0-9]*")


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


class strict:
    """Within it, a Python warning is an error and a log record of WARNING or above is collected; `check()` fails
    naming them."""

    def __enter__(self):
        self._warnings = warnings.catch_warnings()
        self._warnings.__enter__()
        warnings.simplefilter("error")
        self.handler = _Collect()
        logging.getLogger().addHandler(self.handler)
        return self

    def __exit__(self, *exc):
        logging.getLogger().removeHandler(self.handler)
        self._warnings.__exit__(*exc)
        return False

    def check(self):
        logged = [f"{r.name}: {r.getMessage()}" for r in self.handler.records]
        assert not logged, f"the reader logged warnings: {logged}"


def mcap_ros2_parses_name(type_name: str) -> bool:
    return bool(_MCAP_ROS2_NAME.fullmatch(type_name.split("/")[-1]))


def read_all_with_anyreader(bag: Path, without_definition: frozenset[str] = frozenset()) -> dict[str, int]:
    """Opens the bag directory with rosbags.highlevel.AnyReader and deserialises every message of every topic.
    Every connection must carry a type hash (so AnyReader verifies each one) and a definition, except the
    topics named in `without_definition` (types the project has no definition of: recorded with neither), whose
    messages are counted but cannot be deserialised. Returns the messages per topic."""
    from rosbags.highlevel import AnyReader

    counts: dict[str, int] = {}
    with strict() as s:
        with AnyReader([bag]) as reader:
            known = [c for c in reader.connections if c.topic not in without_definition]
            missing_hash = [c.topic for c in known if not (c.digest or "").startswith("RIHS01_")]
            assert not missing_hash, f"connections without a type hash (AnyReader cannot verify them): {missing_hash}"
            no_def = [c.topic for c in known if not c.msgdef.data]
            assert not no_def, f"connections without a definition: {no_def}"
            for conn, _t, raw in reader.messages(connections=reader.connections):
                if conn.topic not in without_definition:
                    reader.deserialize(raw, conn.msgtype)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
            assert sum(counts.values()) == reader.message_count
        s.check()
    return counts


def decode_all_with_mcap_ros2(bag: Path, without_definition: frozenset[str] = frozenset()) -> tuple[dict[str, int],
                                                                                               set[str]]:
    """Reads every file of the bag with mcap (CRCs checked) and decodes every message with mcap_ros2's decoder,
    except those of the topics in `without_definition` (which must have an empty schema). Returns (decoded
    messages per topic, the types whose names mcap_ros2 refuses: see _MCAP_ROS2_NAME)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    decoded: dict[str, int] = {}
    refused: set[str] = set()
    with strict() as s:
        for rel in meta["relative_file_paths"]:
            with open(bag / rel, "rb") as fh:
                reader = make_reader(fh, validate_crcs=True)
                assert reader.get_header().profile == "ros2"
                factory = DecoderFactory()
                for schema, channel, message in reader.iter_messages(log_time_order=True):
                    if channel.topic in without_definition:
                        assert schema is not None and not schema.data, channel.topic
                        continue
                    assert schema is not None and schema.encoding == "ros2msg" and schema.data, channel.topic
                    if not mcap_ros2_parses_name(schema.name):
                        refused.add(schema.name)
                        continue
                    decoder = factory.decoder_for(channel.message_encoding, schema)
                    assert decoder is not None, channel.topic
                    decoder(message.data)
                    decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
        s.check()
    return decoded, refused
