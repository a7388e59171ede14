"""The recorder on a live ROS graph: the real simulator and rclpy publishers (Kilted, Fast DDS) recorded, the bag
read back by rosbags and mcap-ros2-support, replayed by `rcp_bag play` into an rclpy subscriber, and recovered
after a hard kill.

std_msgs/msg/Float64MultiArray is a type rcp_msgs has no definition of: the recorder stores it as raw CDR with an
empty schema, and the test decodes it with rclpy's own deserializer. Publishers whose counts are checked are
reliable and transient local with a history as deep as what they send, so nothing depends on when the recorder's
reader matched; `wait_for_all_acked` says when the recorder's reader has every sample.
"""
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml
from rclpy.duration import Duration
from conftest import RclpyPeer, binary, free_domain, wait_for

UNKNOWN_TOPIC = "/probe/array"
JOINT_TOPIC = "/probe/joint_states"
HOAP3_JOINTS = 28
# Types on the graph that rcp_msgs has no definition of (only the probe's: what every node publishes on
# /rosout and /parameter_events has one).
WITHOUT_DEFINITION = {"std_msgs/msg/Float64MultiArray"}
PROBE_LOG = "probe line for the recorder"


@pytest.fixture
def peer(domain_id):
    p = RclpyPeer(domain_id, "recorder_probe")
    yield p
    p.close()


def latched_qos(depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def start_recorder(procs, domain: int, out: Path, params: Path | None = None):
    args = ["--output", str(out)] + (["--params", str(params)] if params else [])
    p = procs.start("recorder", *args, domain=domain)
    wait_for(lambda: "recorder up" in procs.log_of(p) or p.poll() is not None, 30, "the recorder to come up")
    assert p.poll() is None, procs.log_of(p)
    return p


def bag_dir(out: Path) -> Path:
    dirs = [d for d in out.iterdir() if d.is_dir()]
    assert len(dirs) == 1, f"one bag per run, found {dirs}"
    return dirs[0]


def wait_matched(pub, what: str, timeout: float = 30.0):
    wait_for(lambda: pub.get_subscription_count() >= 1, timeout, f"the recorder to subscribe to {what}")


def stop(p: subprocess.Popen, sig=signal.SIGINT, timeout: float = 20.0) -> int:
    os.killpg(p.pid, sig)
    return p.wait(timeout=timeout)


def metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def read_with_rosbags(bag: Path) -> tuple[dict, dict, dict]:
    """(message counts per topic as read, per topic as metadata says, types per topic), through rosbags."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        declared = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        read: dict[str, int] = {}
        for conn, _t, _raw in reader.messages():
            read[conn.topic] = read.get(conn.topic, 0) + 1
    return read, declared, types


def mcap_messages(bag: Path):
    """Every (schema, channel, message) of every file, in log-time order, CRCs checked."""
    from mcap.reader import make_reader

    out = []
    for rel in metadata(bag)["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            reader = make_reader(fh, validate_crcs=True)
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None, f"{rel}: no summary (unfinished file)"
            out.extend(reader.iter_messages(log_time_order=True))
    return out


# What publish_graph_messages sends, as graph_values reads it back from a decoded message.
PROBED_GRAPH_VALUES = {
    ("/rosout", 30, "recorder_probe", PROBE_LOG, "test_recorder.py", "publish_graph_messages", 7),
    ("/parameter_events", "/recorder_probe", "gain", 8, (0.5, 2.0), "mode", 4, "walk"),
}


def publish_graph_messages(peer) -> list:
    """One rcl_interfaces/Log on /rosout and one ParameterEvent on /parameter_events, with every field the
    check reads set, from latched publishers, so the recorder gets them whenever its readers match."""
    from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue

    log_pub = peer.node.create_publisher(Log, "/rosout", latched_qos(10))
    log_pub.publish(Log(level=Log.WARN, name="recorder_probe", msg=PROBE_LOG, file="test_recorder.py",
                        function="publish_graph_messages", line=7))
    event_pub = peer.node.create_publisher(ParameterEvent, "/parameter_events", latched_qos(10))
    gains = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.5, 2.0])
    mode = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="walk")
    event_pub.publish(ParameterEvent(node="/recorder_probe", new_parameters=[Parameter(name="gain", value=gains)],
                                     changed_parameters=[Parameter(name="mode", value=mode)]))
    return [log_pub, event_pub]


def graph_values(topic: str, msg) -> list[tuple]:
    """The fields PROBED_GRAPH_VALUES compares, of a /rosout or /parameter_events message decoded by mcap_ros2."""
    if topic == "/rosout":
        return [(topic, msg.level, msg.name, msg.msg, msg.file, msg.function, msg.line)]
    if topic == "/parameter_events" and msg.new_parameters and msg.changed_parameters:
        new, changed = msg.new_parameters[0], msg.changed_parameters[0]
        return [(topic, msg.node, new.name, new.value.type, tuple(new.value.double_array_value), changed.name,
                 changed.value.type, changed.value.string_value)]
    return []


def array_values(raws: list[bytes]) -> list[list[float]]:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    return [list(deserialize_message(r, Float64MultiArray).data) for r in raws]


def publish_arrays(pub, n: int, period_s: float, start: int = 0):
    from std_msgs.msg import Float64MultiArray

    t = time.monotonic()
    for i in range(start, start + n):
        pub.publish(Float64MultiArray(data=[float(i), i * 0.5, -1.0]))
        t += period_s
        time.sleep(max(0.0, t - time.monotonic()))


def test_live_run_with_the_simulator_and_an_unknown_type(procs, peer, domain_id, tmp_path):
    """rosbags opens it, mcap-ros2-support decodes every message with a schema, counts equal what was sent,
    and SIGINT leaves a finished bag (summary in every file, metadata.yaml complete)."""
    from std_msgs.msg import Float64MultiArray

    n = 300
    out = tmp_path / "bags"
    procs.start("joint_state_sim", domain=domain_id)
    rec = start_recorder(procs, domain_id, out)
    pub = peer.node.create_publisher(Float64MultiArray, UNKNOWN_TOPIC, latched_qos(n))
    publish_arrays(pub, n, 0.005)
    wait_matched(pub, UNKNOWN_TOPIC)
    assert pub.wait_for_all_acked(Duration(seconds=30)), "recorder never acked"
    graph_pubs = publish_graph_messages(peer)
    for p in graph_pubs:
        wait_matched(p, p.topic_name)
        assert p.wait_for_all_acked(Duration(seconds=30)), f"recorder never acked {p.topic_name}"
    wait_for(lambda: "topic=/joint_states" in procs.log_of(rec), 30, "the recorder to subscribe to /joint_states")
    # Let the simulator's stream run a while under the recorder: 2 s of joint states seen by a probe.
    from sensor_msgs.msg import JointState

    seen = []
    peer.node.create_subscription(JointState, "/joint_states", lambda m: seen.append(1), 100)
    wait_for(lambda: len(seen) >= 400, 30, "400 joint states from the simulator at the probe")
    assert stop(rec) == 0, procs.log_of(rec)
    log = procs.log_of(rec)
    bag = bag_dir(out)

    read, declared, types = read_with_rosbags(bag)
    assert read == {t: c for t, c in declared.items() if c}, "metadata.yaml counts are what the files hold"
    meta = metadata(bag)
    assert meta["message_count"] == sum(read.values())
    assert meta["duration"]["nanoseconds"] > 0 and meta["starting_time"]["nanoseconds_since_epoch"] > 0
    assert all(f["message_count"] > 0 for f in meta["files"])
    assert types[UNKNOWN_TOPIC] == "std_msgs/msg/Float64MultiArray"
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/robot_description"] == "std_msgs/msg/String"
    assert read[UNKNOWN_TOPIC] == n, "every published sample recorded, none twice"
    for topic in ("/joint_states", "/tf", "/tf_static", "/robot_description", "/odom"):
        assert read.get(topic, 0) > 0, f"{topic} from the simulator was not recorded"
    warnings = [ln for ln in log.splitlines() if "WARN no definition known" in ln and "Float64MultiArray" in ln]
    assert len(warnings) == 1, f"the unknown type is warned about once: {warnings}"
    assert not [ln for ln in log.splitlines() if "no definition known" in ln and "rcl_interfaces" in ln], log

    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoded: dict[str, int] = {}
    unknown_raw: list[bytes] = []
    without_schema: set[str] = set()
    stamps: list[int] = []
    graph_seen: list[tuple] = []
    for schema, channel, message in mcap_messages(bag):
        assert channel.message_encoding == "cdr"
        assert "offered_qos_profiles" in channel.metadata
        if not schema.data:
            # rcp_msgs has no definition of these: recorded as raw CDR with an empty schema.
            assert schema.name in WITHOUT_DEFINITION, (channel.topic, schema.name)
            without_schema.add(channel.topic)
            if channel.topic == UNKNOWN_TOPIC:
                unknown_raw.append(message.data)
            continue
        assert schema.encoding == "ros2msg" and schema.data, channel.topic
        assert channel.metadata.get("topic_type_hash", "").startswith("RIHS01_"), channel.topic
        msg = factory.decoder_for(channel.message_encoding, schema)(message.data)
        decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
        assert message.publish_time <= message.log_time + 5_000_000, "publish time is the sender's stamp"
        if channel.topic == "/joint_states":
            assert len(msg.name) == HOAP3_JOINTS and len(msg.position) == HOAP3_JOINTS
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        graph_seen.extend(graph_values(channel.topic, msg))
    assert UNKNOWN_TOPIC in without_schema
    assert {"/rosout", "/parameter_events"} <= decoded.keys(), "rcl_interfaces topics decode from their schemas"
    assert PROBED_GRAPH_VALUES <= set(graph_seen), f"the probe's Log and ParameterEvent decode as sent: {graph_seen}"
    assert decoded == {t: c for t, c in read.items() if t not in without_schema}, "every message with a schema decodes"
    assert array_values(unknown_raw) == [[float(i), i * 0.5, -1.0] for i in range(n)], "raw CDR kept exactly, in order"
    # The simulator's joint states arrive without a gap: each stamp follows the last by one period (200 Hz).
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert len(stamps) > 100 and min(steps) > 0
    period = sorted(steps)[len(steps) // 2]
    assert max(steps) < 1.5 * period, f"a /joint_states sample is missing: gap {max(steps)} ns, period {period} ns"


def test_no_loss_at_1khz_joint_states(procs, peer, domain_id, tmp_path):
    """3000 JointStates of the 28 HOAP-3 joints at 1 kHz from rclpy, all in the bag, in order, on time."""
    from sensor_msgs.msg import JointState

    n, rate_hz = 3000, 1000.0
    out = tmp_path / "bags"
    rec = start_recorder(procs, domain_id, out)
    pub = peer.node.create_publisher(JointState, JOINT_TOPIC, latched_qos(n))
    wait_matched(pub, JOINT_TOPIC)
    names = [f"j{i}" for i in range(HOAP3_JOINTS)]
    t = time.monotonic()
    for i in range(n):
        m = JointState(name=names, position=[float(i)] * HOAP3_JOINTS, velocity=[0.0] * HOAP3_JOINTS,
                       effort=[0.0] * HOAP3_JOINTS)
        m.header.stamp = peer.node.get_clock().now().to_msg()
        pub.publish(m)
        t += 1.0 / rate_hz
        time.sleep(max(0.0, t - time.monotonic()))
    sent_s = time.monotonic() - (t - n / rate_hz)
    assert pub.wait_for_all_acked(Duration(seconds=30)), "recorder never acked"
    assert stop(rec) == 0, procs.log_of(rec)
    bag = bag_dir(out)
    read, declared, _ = read_with_rosbags(bag)
    assert read[JOINT_TOPIC] == declared[JOINT_TOPIC] == n, f"sent {n} in {sent_s:.2f}s, recorded {read[JOINT_TOPIC]}"

    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    seq, lat = [], []
    for schema, channel, message in mcap_messages(bag):
        if channel.topic == JOINT_TOPIC:
            seq.append(int(factory.decoder_for("cdr", schema)(message.data).position[0]))
            lat.append((message.log_time - message.publish_time) / 1e6)
    assert seq == list(range(n)), "in order, none missing, none twice"
    lat.sort()
    p50, p99 = lat[len(lat) // 2], lat[int(len(lat) * 0.99)]
    print(f"1 kHz JointState: {n} sent in {sent_s:.2f}s, all recorded; publish->record latency p50 {p50:.2f} ms, "
          f"p99 {p99:.2f} ms")


def test_play_into_a_fresh_domain_keeps_messages_and_timing(procs, peer, domain_id, tmp_path):
    from std_msgs.msg import Float64MultiArray

    n, period_s = 100, 0.02
    out = tmp_path / "bags"
    rec = start_recorder(procs, domain_id, out)
    pub = peer.node.create_publisher(Float64MultiArray, UNKNOWN_TOPIC, latched_qos(n))
    wait_matched(pub, UNKNOWN_TOPIC)
    # Give the first sample time to flow (ros2-client <-> rclpy start about a second after matching), so the
    # recorded spacing is the publisher's, not a late-joiner burst.
    publish_arrays(pub, 1, 0.0)
    assert pub.wait_for_all_acked(Duration(seconds=30))
    publish_arrays(pub, n - 1, period_s, start=1)
    assert pub.wait_for_all_acked(Duration(seconds=30))
    assert stop(rec) == 0, procs.log_of(rec)
    bag = bag_dir(out)
    recorded = [(m.log_time, m.data) for _s, c, m in mcap_messages(bag) if c.topic == UNKNOWN_TOPIC]
    assert len(recorded) == n

    play_domain = free_domain()
    sub_peer = RclpyPeer(play_domain, "play_probe")
    try:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        got: list[tuple[float, list[float]]] = []
        lock = threading.Lock()

        def on_msg(m):
            with lock:
                got.append((time.monotonic(), list(m.data)))

        sub_peer.node.create_subscription(Float64MultiArray, UNKNOWN_TOPIC, on_msg,
                                          QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        player = procs.start("rcp_bag", "play", str(bag), "--domain", str(play_domain), "--topics", UNKNOWN_TOPIC,
                             "--wait-for-subscribers-s", "3")
        assert player.wait(timeout=60) == 0, procs.log_of(player)
        wait_for(lambda: len(got) >= n, 10, f"{n} played messages (got {len(got)})")
    finally:
        sub_peer.close()
    with lock:
        values = [v for _t, v in got]
        arrivals = [t for t, _v in got]
    assert values == array_values([d for _t, d in recorded]), "the same messages, in order"
    # Timing: each arrival, relative to the first, within tolerance of the recorded spacing.
    rec_rel = [(t - recorded[0][0]) / 1e9 for t, _d in recorded]
    got_rel = [t - arrivals[0] for t in arrivals]
    errors = sorted(abs(a - b) for a, b in zip(rec_rel, got_rel))
    median, worst = errors[len(errors) // 2], errors[-1]
    print(f"play timing error vs recording: median {median * 1e3:.2f} ms, max {worst * 1e3:.2f} ms over "
          f"{rec_rel[-1]:.2f}s")
    assert median < 0.005 and worst < 0.05, (median, worst)


def test_kill_9_then_recover_keeps_everything_up_to_the_last_flush(procs, peer, domain_id, tmp_path):
    from std_msgs.msg import Float64MultiArray

    period_s = 0.01
    out = tmp_path / "bags"
    rec = start_recorder(procs, domain_id, out)
    pub = peer.node.create_publisher(Float64MultiArray, UNKNOWN_TOPIC, latched_qos(1000))
    wait_matched(pub, UNKNOWN_TOPIC)
    sent_at: list[float] = []
    t = time.monotonic()
    deadline = t + 4.0
    i = 0
    while time.monotonic() < deadline:
        pub.publish(Float64MultiArray(data=[float(i), i * 0.5, -1.0]))
        sent_at.append(time.monotonic())
        i += 1
        t += period_s
        time.sleep(max(0.0, t - time.monotonic()))
    killed_at = time.monotonic()
    assert stop(rec, signal.SIGKILL) == -signal.SIGKILL
    bag = bag_dir(out)

    info = subprocess.run([str(binary("rcp_bag")), "info", str(bag)], capture_output=True, text=True, timeout=60)
    assert "panicked" not in info.stderr, info.stderr
    r = subprocess.run([str(binary("rcp_bag")), "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "rebuilt" in r.stderr, r.stderr

    read, declared, _ = read_with_rosbags(bag)
    assert read == {t: c for t, c in declared.items() if c}, "recovered metadata.yaml matches the files"
    raws = [m.data for _s, c, m in mcap_messages(bag) if c.topic == UNKNOWN_TOPIC]
    values = [int(v[0]) for v in array_values(raws)]
    assert values == list(range(len(values))), "a gapless prefix of what was sent"
    # Chunks are flushed at least once a second: what was sent more than 1 s (plus delivery margin) before the
    # kill is in the bag.
    must_have = sum(1 for s in sent_at if s < killed_at - 1.5)
    print(f"kill -9: sent {len(sent_at)}, recovered {len(values)}, required at least {must_have}")
    assert len(values) >= must_have


TEXT_TOPIC = "/probe/text"


def test_kill_9_mid_run_then_the_next_recorder_recovers_the_bag_it_left_open(procs, peer, domain_id, tmp_path):
    """Issue 19, durability: the recorder is killed with SIGKILL while messages flow. Started again on the same
    folder, it recovers the bag the killed one left open (the file as the kill left it kept as `.damaged`), and
    rosbags' AnyReader, mcap-ros2-support and `rcp_bag info` read that bag whole, without an error or a warning.
    Chunks reach the OS at least every flush interval (1 s) and a SIGKILL takes nothing the OS has, so what was
    sent more than that (plus a delivery margin) before the kill is in the bag, as a gapless prefix."""
    from std_msgs.msg import String

    from bag_readers import decode_all_with_mcap_ros2, read_all_with_anyreader

    period_s = 0.01
    out = tmp_path / "bags"
    rec = start_recorder(procs, domain_id, out)
    pub = peer.node.create_publisher(String, TEXT_TOPIC, latched_qos(1000))
    wait_matched(pub, TEXT_TOPIC)
    sent_at: list[float] = []
    t = time.monotonic()
    deadline = t + 4.0
    while time.monotonic() < deadline:
        pub.publish(String(data=str(len(sent_at))))
        sent_at.append(time.monotonic())
        t += period_s
        time.sleep(max(0.0, t - time.monotonic()))
    killed_at = time.monotonic()
    assert stop(rec, signal.SIGKILL) == -signal.SIGKILL
    first = bag_dir(out)
    marker = first / ".recording"
    assert marker.exists(), "a bag being written is marked open"

    again = start_recorder(procs, domain_id, out)
    wait_for(lambda: not marker.exists() or again.poll() is not None, 60,
             "the restarted recorder to recover the bag the killed one left open")
    assert again.poll() is None, procs.log_of(again)
    assert "bag recovered" in procs.log_of(again), procs.log_of(again)
    assert list(first.glob("*.mcap.damaged")), "the file as the kill left it is kept beside the recovered one"

    read = read_all_with_anyreader(first)
    decoded, refused = decode_all_with_mcap_ros2(first)
    assert decoded == read and not refused
    info = subprocess.run([str(binary("rcp_bag")), "info", str(first)], capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    assert f"Messages:          {sum(read.values())}" in info.stdout, info.stdout
    from rosbags.highlevel import AnyReader

    with AnyReader([first]) as reader:
        conns = [c for c in reader.connections if c.topic == TEXT_TOPIC]
        values = [int(reader.deserialize(raw, c.msgtype).data) for c, _t, raw in reader.messages(connections=conns)]
    assert values == list(range(len(values))), "a gapless prefix of what was sent"
    must_have = sum(1 for s in sent_at if s < killed_at - 1.5)
    print(f"kill -9 then restart: sent {len(sent_at)}, recovered {len(values)}, required at least {must_have}")
    assert len(values) >= must_have
    assert stop(again) == 0, procs.log_of(again)
