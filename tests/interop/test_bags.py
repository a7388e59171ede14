"""Bags written by the project's code, read by the tools ROS users have: rosbags (rosbag2 directory reader) and
mcap / mcap-ros2-support (MCAP reader and ROS 2 CDR decoder), plus rcp_bag's own commands on the same bags."""
import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from bag_readers import mcap_ros2_parses_name
from conftest import BIN_DIR, binary, spin_for, spin_until

UNKNOWN_TOPIC = "/unknown_thing"
ACTION_FEEDBACK_TYPES = {f"rcp_msgs/action/{a}_FeedbackMessage" for a in ("Walk", "Turn", "GoTo", "Grab", "Drop",
                                                                          "MoveHead")}


def sample_bag(tmp_path: Path, n: int = 50, split_bytes: int | None = None) -> tuple[Path, dict]:
    exe = BIN_DIR / "examples" / "sample_bag"
    if not exe.exists():
        pytest.fail(f"{exe} is missing: build it with `cargo build --release -p rcp_bagfile --example sample_bag`")
    bag = tmp_path / "bag"
    args = [str(exe), str(bag), str(n)] + ([str(split_bytes)] if split_bytes else [])
    out = subprocess.run(args, check=True, capture_output=True, text=True, timeout=120)
    return bag, json.loads(out.stdout)


def mcap_files(bag: Path) -> list[Path]:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return [bag / p for p in meta["relative_file_paths"]]


@pytest.mark.parametrize("split_bytes", [None, 64 * 1024])
def test_rosbags_opens_the_directory_and_counts_match(tmp_path, split_bytes):
    from rosbags.rosbag2 import Reader

    bag, written = sample_bag(tmp_path, 200, split_bytes)
    if split_bytes:
        assert len(mcap_files(bag)) > 1, "the split case must really split"
    with Reader(bag) as reader:
        per_topic = {c.topic: c.msgcount for c in reader.connections}
        read = {}
        for conn, _t, _raw in reader.messages():
            read[conn.topic] = read.get(conn.topic, 0) + 1
        types = {c.topic: c.msgtype for c in reader.connections}
        durability = {c.topic: [q.durability.name for q in c.ext.offered_qos_profiles] for c in reader.connections}
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert durability["/robot_description"] == ["TRANSIENT_LOCAL"]
    assert read == per_topic, "metadata.yaml counts are what the files hold"
    for topic, n in written["counts"].items():
        # A latched message is repeated once at the start of every further split file, as rosbag2 does.
        extra = (len(mcap_files(bag)) - 1) if durability[topic] == ["TRANSIENT_LOCAL"] else 0
        assert read[topic] == n + extra, topic


def test_mcap_ros2_decodes_every_message_of_every_known_topic(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag, written = sample_bag(tmp_path, 100)
    decoded: dict[str, int] = {}
    unknown = 0
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            reader = make_reader(fh, validate_crcs=True)
            header = reader.get_header()
            assert header.profile == "ros2"
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            for ch in summary.channels.values():
                assert ch.message_encoding == "cdr"
                assert "offered_qos_profiles" in ch.metadata
                schema = summary.schemas[ch.schema_id]
                assert schema.encoding == "ros2msg"
            factory = DecoderFactory()
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                if channel.topic == UNKNOWN_TOPIC:
                    assert schema.data == b"", "an unknown type gets an empty schema"
                    unknown += 1
                    continue
                if not mcap_ros2_parses_name(schema.name):
                    # Action parts: beyond mcap-ros2-support's name rule (bag_readers.py); rosbags reads them.
                    assert schema.name in ACTION_FEEDBACK_TYPES, schema.name
                    continue
                decoder = factory.decoder_for(channel.message_encoding, schema)
                assert decoder is not None, channel.topic
                msg = decoder(message.data)
                if channel.topic == "/rcp/transcript":
                    assert msg.profile == "operator"
                decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
            metas = {m.name: m.metadata for m in reader.iter_metadata()}
            assert "serialized_metadata" in metas["rosbag2"]
            assert yaml.safe_load(metas["rosbag2"]["serialized_metadata"])["rosbag2_bagfile_information"]
    expected = {t: n for t, n in written["counts"].items()
                if t != UNKNOWN_TOPIC and not t.endswith("/_action/feedback")}
    assert decoded == expected
    assert unknown == written["counts"][UNKNOWN_TOPIC]


def test_anyreader_verifies_every_type_hash_and_deserialises_every_message(tmp_path):
    """Issue 19: AnyReader refused the bags, because the stored definitions of action-derived types named their
    nested part `rcp_msgs/Drop_Feedback` (read as `rcp_msgs/msg/Drop_Feedback`), so the hash it computed from
    the text was not the stored one. Every topic of a known type carries a hash here, action feedback included;
    AnyReader checks each and deserialises every message; mcap-ros2-support decodes every message whose type
    name its parser accepts. Neither may warn."""
    from bag_readers import decode_all_with_mcap_ros2, read_all_with_anyreader

    bag, written = sample_bag(tmp_path, 100)
    # The one topic of a type without a definition cannot be deserialised by anyone: the readers skip it.
    read = read_all_with_anyreader(bag, without_definition={UNKNOWN_TOPIC})
    assert read == written["counts"]
    expected = {t: n for t, n in written["counts"].items() if t != UNKNOWN_TOPIC}
    decoded, refused = decode_all_with_mcap_ros2(bag, without_definition={UNKNOWN_TOPIC})
    assert refused == ACTION_FEEDBACK_TYPES, "only the action parts are beyond mcap-ros2-support's name rule"
    feedback_topics = {t for t in expected if t.endswith("/_action/feedback")}
    assert len(feedback_topics) == 6
    assert decoded == {t: n for t, n in expected.items() if t not in feedback_topics}


def test_rcp_bag_info_and_sessions_agree_with_the_python_readers(tmp_path):
    from rosbags.rosbag2 import Reader

    bag, written = sample_bag(tmp_path, 30)
    info = subprocess.run([str(binary("rcp_bag")), "info", str(bag)], check=True, capture_output=True, text=True,
                          timeout=60).stdout
    with Reader(bag) as reader:
        assert f"Messages:          {reader.message_count}" in info
        for c in reader.connections:
            assert f"Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | Serialization Format: cdr" in info
    sessions = json.loads(subprocess.run([str(binary("rcp_bag")), "sessions", "--json", str(bag)], check=True,
                                         capture_output=True, text=True, timeout=60).stdout)
    assert len(sessions) == written["sessions"] == 1
    assert sessions[0]["profile"] == "operator" and sessions[0]["end_ns"] > sessions[0]["start_ns"]
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert "operator" in custom["rcp_sessions"], "sessions are visible to rosbag2 tools through custom_data"


def test_a_truncated_bag_is_refused_clearly_then_recovered(tmp_path):
    from rosbags.rosbag2 import Reader

    bag, written = sample_bag(tmp_path, 400, 256 * 1024)
    files = mcap_files(bag)
    last = files[-1]
    data = last.read_bytes()
    last.write_bytes(data[: len(data) * 2 // 3])
    strict = subprocess.run([str(binary("rcp_bag")), "play", "--dry-run", str(bag)], capture_output=True, text=True,
                            timeout=60)
    assert strict.returncode != 0
    assert "recover" in strict.stderr and "panicked" not in strict.stderr
    cut = last.read_bytes()
    rec = subprocess.run([str(binary("rcp_bag")), "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert rec.returncode == 0, rec.stderr
    with Reader(bag) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count
    assert 0 < n < sum(written["counts"].values()) + len(files)
    # The cut file is kept as it was, beside the rebuilt one.
    assert (bag / f"{last.name}.damaged").read_bytes() == cut
    assert "lost bytes" in rec.stderr and "unfinished write" in rec.stderr, rec.stderr


def test_recover_skips_a_damaged_chunk_keeps_the_original_and_reports_the_loss(tmp_path):
    """Issue 19: bytes flipped inside a chunk in the middle of a finished file. `rcp_bag recover` rebuilds the
    file from every other chunk (those after the bad one included), keeps the damaged file byte for byte as
    `<file>.damaged`, says which bytes and how many messages of which topic were lost, and the rebuilt bag opens
    in rosbags' AnyReader and mcap-ros2-support without an error or a warning."""
    from mcap.reader import make_reader

    from bag_readers import decode_all_with_mcap_ros2, read_all_with_anyreader

    bag, _written = sample_bag(tmp_path, 400, 512 * 1024)
    total = sum(read_all_with_anyreader(bag, without_definition={UNKNOWN_TOPIC}).values())
    target, chunks = None, []
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            chunks = sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
        if len(chunks) >= 3:
            target = f
            break
    assert target is not None, "some file has a chunk with chunks before and after it"
    bad = chunks[len(chunks) // 2]
    data = bytearray(target.read_bytes())
    mid = bad.chunk_start_offset + bad.chunk_length // 2
    for i in range(mid, mid + 16):
        data[i] ^= 0xA5
    target.write_bytes(bytes(data))
    damaged = bytes(data)

    rec = subprocess.run([str(binary("rcp_bag")), "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert rec.returncode == 0, rec.stderr
    assert (bag / f"{target.name}.damaged").read_bytes() == damaged, "the original is kept, byte for byte"
    end = bad.chunk_start_offset + bad.chunk_length
    line = next((ln for ln in rec.stderr.splitlines() if "lost bytes" in ln), "")
    assert f"lost bytes {bad.chunk_start_offset}..{end}" in line, rec.stderr
    lost = int(line.split("bytes, ")[1].split(" messages")[0])
    assert 0 < lost < total, line

    read = read_all_with_anyreader(bag, without_definition={UNKNOWN_TOPIC})
    assert sum(read.values()) == total - lost, "every message but the bad chunk's"
    # The chunks after the bad one are back: the last message of the bag is.
    with open(target, "rb") as fh:
        last_time = max(m.log_time for _s, _c, m in make_reader(fh).iter_messages())
    assert last_time == max(c.message_end_time for c in chunks)
    decoded, _refused = decode_all_with_mcap_ros2(bag, without_definition={UNKNOWN_TOPIC})
    assert sum(decoded.values()) == sum(n for t, n in read.items()
                                        if t != UNKNOWN_TOPIC and not t.endswith("/_action/feedback"))


def test_rcp_bag_output_into_a_closed_pipe_ends_quietly(tmp_path):
    """`rcp_bag info BAG | head -1`: head leaves after one line, rcp_bag ends without a panic or an error."""
    bag, _ = sample_bag(tmp_path, 30)
    for args in (["info", str(bag)], ["sessions", str(bag)], ["sessions", "--json", str(bag)]):
        # The reading end is closed before rcp_bag writes anything, so every write of it fails with EPIPE.
        read_fd, write_fd = os.pipe()
        os.close(read_fd)
        try:
            out = subprocess.run([str(binary("rcp_bag")), *args], stdout=write_fd, stderr=subprocess.PIPE, text=True,
                                 timeout=60)
        finally:
            os.close(write_fd)
        assert out.returncode == 0, (args, out.returncode, out.stderr)
        assert "panicked" not in out.stderr and "Error" not in out.stderr, (args, out.stderr)


LATCHED_TOPIC = "/probe/latched"
TICK_TOPIC = "/probe/tick"
STRING_SCHEMA = b"string data\n"


def _qos_yaml(durability: str, publishers: int) -> str:
    """offered_qos_profiles as rosbag2 writes them for publishers whose history discovery did not report."""
    inf = "\n    sec: 9223372036\n    nsec: 854775807"
    one = (f"- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: {durability}\n"
           f"  deadline:{inf}\n  lifespan:{inf}\n  liveliness: automatic\n  liveliness_lease_duration:{inf}\n"
           f"  avoid_ros_namespace_conventions: false")
    return "\n".join([one] * publishers)


def latched_bag(path: Path, latched: list[str], ticks: int, tick_period_ns: int) -> Path:
    """One MCAP file: the `latched` strings on a transient-local topic recorded from as many publishers (like
    /tf_static from several static broadcasters), then `ticks` volatile messages that keep the player going."""
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    t0 = 1_760_000_000_000_000_000
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="interop test")
        schema = w.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=STRING_SCHEMA)
        latched_ch = w.register_channel(LATCHED_TOPIC, "cdr", schema,
                                        {"offered_qos_profiles": _qos_yaml("transient_local", len(latched))})
        tick_ch = w.register_channel(TICK_TOPIC, "cdr", schema, {"offered_qos_profiles": _qos_yaml("volatile", 1)})
        for i, text in enumerate(latched):
            t = t0 + i * 1_000_000
            w.add_message(latched_ch, log_time=t, publish_time=t, data=serialize_message(String(data=text)), sequence=i)
        for i in range(ticks):
            t = t0 + (i + 1) * tick_period_ns
            w.add_message(tick_ch, log_time=t, publish_time=t, data=serialize_message(String(data=f"tick {i}")),
                          sequence=i)
        w.finish()
    return path


def test_play_keeps_every_latched_sample_for_a_late_joiner(procs, rclpy_node, domain_id, tmp_path):
    """A subscriber that joins after the latched samples were played and acknowledged still gets every one of
    them, as it would from their publishers (each kept its own), not only the last one played."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    latched = [f"static transform {i}" for i in range(5)]
    tick_period_ns = 100_000_000
    # Ticks for 60 s of bag time: the player is still up whenever the late subscriber matches.
    bag = latched_bag(tmp_path / "latched.mcap", latched, ticks=600, tick_period_ns=tick_period_ns)
    ticks: list[str] = []
    early: list[str] = []
    got: list[str] = []
    latched_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
    rclpy_node.create_subscription(String, TICK_TOPIC, lambda m: ticks.append(m.data),
                                   QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    # An early reader acknowledges every latched sample: only acknowledged samples beyond the writer's history
    # depth are dropped, so without it even a depth of 1 would keep them all.
    rclpy_node.create_subscription(String, LATCHED_TOPIC, lambda m: early.append(m.data), latched_qos)
    player = procs.start("rcp_bag", "play", str(bag), "--domain", str(domain_id), "--wait-for-subscribers-s", "2")
    spin_until(rclpy_node, lambda: len(early) >= len(latched) or player.poll() is not None, 30,
               f"{len(latched)} latched samples at the early subscriber (got {early})")
    assert early == latched, procs.log_of(player)
    # RustDDS trims a writer's acknowledged history on a 6 s timer: the late subscriber joins after 7 s of
    # played ticks (bag time, which the player follows), when a too shallow history has been trimmed.
    seen = len(ticks)
    spin_until(rclpy_node, lambda: len(ticks) >= seen + 7_000_000_000 // tick_period_ns or player.poll() is not None,
               30, "7 s of ticks from the player")
    assert player.poll() is None, procs.log_of(player)
    rclpy_node.create_subscription(String, LATCHED_TOPIC, lambda m: got.append(m.data), latched_qos)
    spin_until(rclpy_node, lambda: len(got) >= len(latched), 30, f"{len(latched)} latched samples (got {got})")
    assert got == latched, "every latched sample, in the order played, none twice"


ACTUATION = {
    "/joint_trajectory": ("trajectory_msgs.msg", "JointTrajectory"),
    "/initialpose": ("geometry_msgs.msg", "PoseWithCovarianceStamped"),
    "/gait_planner/walk/_action/status": ("action_msgs.msg", "GoalStatusArray"),
}


def actuation_bag(path: Path, ticks: int, tick_period_ns: int) -> Path:
    """One MCAP file: `ticks` messages on a harmless topic, and after each one a message on every actuation topic
    (a trajectory, a pose fix, an action's status), so the player sends both kinds all along."""
    import importlib

    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    t0 = 1_760_000_000_000_000_000
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="interop test")
        string_schema = w.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=STRING_SCHEMA)
        qos = {"offered_qos_profiles": _qos_yaml("volatile", 1)}
        tick_ch = w.register_channel(TICK_TOPIC, "cdr", string_schema, qos)
        channels = {}
        for topic, (module, name) in ACTUATION.items():
            pkg = module.split(".")[0]
            # Playing needs no schema text: rcp_bag publishes the recorded bytes as they are.
            schema = w.register_schema(name=f"{pkg}/msg/{name}", encoding="ros2msg", data=b"")
            channels[topic] = (w.register_channel(topic, "cdr", schema, qos),
                               getattr(importlib.import_module(module), name))
        seq = 0
        for i in range(ticks):
            t = t0 + i * tick_period_ns
            w.add_message(tick_ch, log_time=t, publish_time=t, data=serialize_message(String(data=f"tick {i}")),
                          sequence=seq)
            for k, (ch, cls) in enumerate(channels.values()):
                seq += 1
                w.add_message(ch, log_time=t + k + 1, publish_time=t + k + 1, data=serialize_message(cls()),
                              sequence=seq)
        w.finish()
    return path


@pytest.mark.parametrize("include_actuation", [False, True], ids=["default", "include-actuation"])
def test_play_publishes_actuation_topics_only_when_asked(procs, rclpy_node, domain_id, tmp_path, include_actuation):
    """Replaying a bag into a live domain does not move the robot: without --include-actuation no actuation topic
    gets a publisher or a message, while a harmless topic of the same bag is played and seen; with it they are."""
    import importlib

    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    ticks_in_bag, period_ns = 30, 100_000_000
    bag = actuation_bag(tmp_path / "actuation.mcap", ticks_in_bag, period_ns)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    ticks: list[str] = []
    got: dict[str, int] = {t: 0 for t in ACTUATION}
    rclpy_node.create_subscription(String, TICK_TOPIC, lambda m: ticks.append(m.data), qos)
    for topic, (module, name) in ACTUATION.items():
        rclpy_node.create_subscription(getattr(importlib.import_module(module), name), topic,
                                       lambda _m, t=topic: got.__setitem__(t, got[t] + 1), qos)
    flag = ["--include-actuation"] if include_actuation else []
    player = procs.start("rcp_bag", "play", str(bag), "--domain", str(domain_id), "--wait-for-subscribers-s", "2",
                         *flag)
    spin_until(rclpy_node, lambda: ticks or player.poll() is not None, 30, "a tick from the player")
    assert player.poll() is None, procs.log_of(player)
    # While the player runs: the graph shows its writer of the harmless topic, and of the actuation ones only
    # when asked for.
    spin_until(rclpy_node, lambda: rclpy_node.get_publishers_info_by_topic(TICK_TOPIC), 10, "the tick publisher")
    actuation_publishers = {t: len(rclpy_node.get_publishers_info_by_topic(t)) for t in ACTUATION}
    spin_until(rclpy_node, lambda: player.poll() is not None, 30, "the player to finish the bag")
    assert player.returncode == 0, procs.log_of(player)
    log = procs.log_of(player)
    note = [line for line in log.splitlines() if "leaving out actuation topics" in line]
    if include_actuation:
        spin_until(rclpy_node, lambda: all(n >= ticks_in_bag for n in got.values()), 10,
                   f"{ticks_in_bag} messages on every actuation topic (got {got})")
        assert all(actuation_publishers.values()), actuation_publishers
        assert not note, log
    else:
        # An observation window for stragglers: the harmless topic's messages all came, none of the others may.
        spin_for(rclpy_node, 0.5)
        assert len(ticks) == ticks_in_bag, f"the harmless topic was played whole ({len(ticks)} of {ticks_in_bag})"
        assert got == {t: 0 for t in ACTUATION}, got
        assert actuation_publishers == {t: 0 for t in ACTUATION}, actuation_publishers
        assert len(note) == 1, log
        assert all(t in note[0] for t in ACTUATION) and "--include-actuation" in note[0], note[0]
