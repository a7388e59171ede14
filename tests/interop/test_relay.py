"""delay_relay between two DDS domains, against real rclpy nodes (Kilted, Fast DDS) on both sides.

Publishers in one domain, subscribers in the other, both ways; the payload carries its send time (same process,
same monotonic clock), so each sample's latency through the relay is measured and compared with the configured
delay. Float64MultiArray and Twist are types the relay has no Rust struct for: it forwards raw CDR.
"""
import signal
import time

import pytest
from conftest import RclpyPeer, free_domain, wait_for

UPLINK_DELAY_S = 0.5
DOWNLINK_DELAY_S = 1.0
# The relay's own error is well under a millisecond; the rest is rclpy callback and DDS delivery.
EARLY_TOLERANCE_S = 0.002
LATE_TOLERANCE_S = 0.1


@pytest.fixture
def domains(domain_id):
    return domain_id, free_domain()


@pytest.fixture
def peers(domains):
    robot, ground = domains
    r, g = RclpyPeer(robot, "robot_probe"), RclpyPeer(ground, "ground_probe")
    yield r, g
    r.close()
    g.close()


def relay_config(tmp_path, robot: int, ground: int, qos_depth: int = 10) -> str:
    path = tmp_path / "relay.yaml"
    path.write_text(f"""
qos_depth: {qos_depth}
robot_domain_id: {robot}
ground_domain_id: {ground}
uplink:
  delay_s: {UPLINK_DELAY_S}
  topics: [/probe/cmd, /probe/twist]
downlink:
  delay_s: {DOWNLINK_DELAY_S}
  topics: ['/probe/telemetry.*']
rcp:
  enabled: false
store:
  memory_bytes: 1048576
  max_messages: 100000
discovery_interval_s: 0.2
link_state_rate_hz: 5.0
rng_seed: 1
""")
    return str(path)


class Stream:
    """Publishes stamped samples on one side and records their latency on the other."""

    def __init__(self, pub_peer: RclpyPeer, sub_peer: RclpyPeer, msg_type, topic: str, stamp, read_stamp,
                 pub_depth: int = 10, sub_depth: int = 100):
        self.latencies: list[float] = []
        self.samples: list[tuple[float, float]] = []  # (send time, latency)
        self.received = 0
        self.pub_peer, self.stamp, self.read_stamp = pub_peer, stamp, read_stamp
        self.msg_type = msg_type
        self.pub = pub_peer.node.create_publisher(msg_type, topic, pub_depth)
        sub_peer.node.create_subscription(msg_type, topic, self._on_sample, sub_depth)

    def _on_sample(self, msg):
        now = time.monotonic()
        sent = self.read_stamp(msg)
        self.latencies.append(now - sent)
        self.samples.append((sent, now - sent))
        self.received += 1

    def publish(self) -> float:
        """Publishes one sample; returns its stamp (its send time, which also names it)."""
        msg = self.msg_type()
        t = time.monotonic()
        self.stamp(msg, t)
        self.pub.publish(msg)
        return t


def float_array_stream(pub_peer, sub_peer, topic, **depths):
    from std_msgs.msg import Float64MultiArray

    def stamp(m, t):
        m.data = [t, 1.0, 2.0, 3.0]

    return Stream(pub_peer, sub_peer, Float64MultiArray, topic, stamp, lambda m: m.data[0], **depths)


def twist_stream(pub_peer, sub_peer, topic):
    from geometry_msgs.msg import Twist

    def stamp(m, t):
        m.linear.x = t
        m.angular.z = 0.25

    return Stream(pub_peer, sub_peer, Twist, topic, stamp, lambda m: m.linear.x)


def run_streams(streams, rate_hz: float, settle_s: float, measure_s: float):
    """Publishes on every stream until each has delivered once (discovery), then for `measure_s` more."""
    period = 1.0 / rate_hz
    deadline = time.monotonic() + settle_s
    while not all(s.received for s in streams):
        assert time.monotonic() < deadline, f"no sample crossed the relay within {settle_s} s: " + \
            ", ".join(f"{s.pub.topic_name}={s.received}" for s in streams)
        for s in streams:
            s.publish()
        time.sleep(period)
    for s in streams:
        s.latencies.clear()
    end = time.monotonic() + measure_s
    sent = 0
    while time.monotonic() < end:
        for s in streams:
            s.publish()
        sent += 1
        time.sleep(period)
    return sent


def assert_delayed(stream: Stream, delay_s: float, sent: int, what: str):
    lat = sorted(stream.latencies)
    assert len(lat) >= 0.9 * sent, f"{what}: only {len(lat)} of {sent} samples measured"
    assert lat[0] >= delay_s - EARLY_TOLERANCE_S, f"{what}: a sample arrived after {lat[0]:.4f} s < {delay_s} s"
    p99 = lat[int(0.99 * (len(lat) - 1))]
    print(f"{what}: {len(lat)} samples, latency - delay: min {1e3 * (lat[0] - delay_s):.2f} ms, "
          f"p50 {1e3 * (lat[len(lat) // 2] - delay_s):.2f} ms, p99 {1e3 * (p99 - delay_s):.2f} ms")
    assert p99 <= delay_s + LATE_TOLERANCE_S, f"{what}: p99 latency {p99:.4f} s for a {delay_s} s delay"


def test_relay_delays_both_ways_with_types_it_has_no_struct_for(procs, domains, peers, tmp_path):
    robot_domain, ground_domain = domains
    robot, ground = peers
    relay = procs.start("delay_relay", "--relay-config", relay_config(tmp_path, robot_domain, ground_domain))
    down = float_array_stream(robot, ground, "/probe/telemetry")
    up = float_array_stream(ground, robot, "/probe/cmd")
    twist_up = twist_stream(ground, robot, "/probe/twist")
    sent = run_streams([down, up, twist_up], rate_hz=50, settle_s=30, measure_s=3.0)
    assert relay.poll() is None, procs.log_of(relay)
    assert_delayed(down, DOWNLINK_DELAY_S, sent, "downlink Float64MultiArray")
    assert_delayed(up, UPLINK_DELAY_S, sent, "uplink Float64MultiArray")
    assert_delayed(twist_up, UPLINK_DELAY_S, sent, "uplink Twist")
    # SIGINT: a clean exit, with every endpoint gone before its participant (RustDDS logs a late one at ERROR).
    relay.send_signal(signal.SIGINT)
    assert relay.wait(timeout=15) == 0, procs.log_of(relay)
    errors = [line for line in procs.log_of(relay).splitlines() if " ERROR " in line]
    assert not errors, errors


def test_topics_not_selected_do_not_cross(procs, domains, peers, tmp_path):
    robot_domain, ground_domain = domains
    robot, ground = peers
    procs.start("delay_relay", "--relay-config", relay_config(tmp_path, robot_domain, ground_domain))
    selected = float_array_stream(robot, ground, "/probe/telemetry_ok")
    other = float_array_stream(robot, ground, "/probe/other")
    # /probe/cmd is an uplink topic: published on the robot side it must not go down.
    wrong_way = float_array_stream(robot, ground, "/probe/cmd")
    run_streams([selected], rate_hz=20, settle_s=30, measure_s=2.0 + DOWNLINK_DELAY_S)
    for _ in range(40):
        other.publish()
        wrong_way.publish()
        time.sleep(0.05)
    time.sleep(DOWNLINK_DELAY_S + 0.5)  # what would have crossed has had the delay to do so
    assert selected.received > 0
    assert other.received == 0, "a topic no pattern selects crossed the link"
    # Ground peer's own /probe/cmd subscription sees nothing from the robot side.
    assert wrong_way.received == 0, "an uplink topic was carried down"


def test_delay_changes_through_ros_parameters_and_link_state_is_published(procs, domains, peers, tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    robot_domain, ground_domain = domains
    robot, ground = peers
    procs.start("delay_relay", "--relay-config", relay_config(tmp_path, robot_domain, ground_domain))
    down = float_array_stream(robot, ground, "/probe/telemetry")
    run_streams([down], rate_hz=50, settle_s=30, measure_s=1.0)

    client = robot.node.create_client(SetParameters, "/delay_relay/set_parameters")
    assert client.wait_for_service(timeout_sec=20), "/delay_relay/set_parameters never appeared"

    def set_param(name, value):
        req = SetParameters.Request()
        req.parameters = [Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                    double_value=value))]
        fut = client.call_async(req)
        wait_for(fut.done, 10, f"answer to setting {name}")
        return fut.result().results[0]

    refused = set_param("downlink_loss", 1.5)
    assert not refused.successful and "loss" in refused.reason
    new_delay = 2.0
    assert set_param("downlink_delay_s", new_delay).successful
    # Messages sent after the change take the new delay (those in flight keep the old one). The change reaches
    # the link a moment after the service answers: samples of the first 50 ms are not judged.
    changed_at = time.monotonic() + 0.05
    end = changed_at + 2.0
    sent = 0
    while time.monotonic() < end:
        down.publish()
        sent += 1
        time.sleep(0.02)

    def after_change():
        return [lat for t, lat in down.samples if t >= changed_at]
    wait_for(lambda: len(after_change()) >= 0.8 * sent, new_delay + 10, "samples sent after the change")
    late = sorted(after_change())
    assert late[0] >= new_delay - EARLY_TOLERANCE_S, f"after the change a sample took only {late[0]:.3f} s"
    assert late[int(0.99 * (len(late) - 1))] <= new_delay + LATE_TOLERANCE_S
    # Order was kept across the change: send times arrive increasing.
    sends = [t for t, _ in down.samples]
    assert sends == sorted(sends), "the delay change reordered the stream"

    # /link_state is published on both domains with the project's type.
    for peer in (robot, ground):
        wait_for(lambda: "rcp_msgs/msg/LinkState" in dict(peer.node.get_topic_names_and_types()).get("/link_state", []),
                 15, "/link_state with its type in the graph")


def paced(rate_hz: float):
    """Yields once for each sample due at `rate_hz`. A late wake (a loaded machine sleeps long) is made up with a
    burst, so the stream keeps its rate on average; more than 0.1 s behind, the schedule starts again from now."""
    period = 1.0 / rate_hz
    due = time.monotonic()
    while True:
        now = time.monotonic()
        if now < due:
            time.sleep(due - now)
        elif now - due > 0.1:
            due = now
        yield
        due += period


def missing_runs(sent_at: list[float], arrived: set[float]) -> list[tuple[int, int]]:
    """Runs (first index, last index) of samples, named by their send times, that never arrived."""
    runs, start = [], None
    for i in range(len(sent_at)):
        if sent_at[i] not in arrived:
            start = i if start is None else start
        elif start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(sent_at) - 1))
    return runs


def run_length_s(sent_at: list[float], run: tuple[int, int]) -> float:
    """How much of the stream a run of missing samples is: from the last sample before it to the first after it,
    less one period (the stream's own spacing)."""
    a, b = run
    before = sent_at[max(a - 1, 0)]
    after = sent_at[min(b + 1, len(sent_at) - 1)]
    period = (sent_at[-1] - sent_at[0]) / max(len(sent_at) - 1, 1)
    return max(after - before - period, 0.0)


# What the relay logs when the dead reader's window is full and it switches writers (docs/dds-notes.md).
SWITCHED = "switched writers"
# RustDDS's send window: the dead reader holds it full once this many samples have gone unacknowledged.
WINDOW = 8192
# Samples sent after the switch that must all arrive: "back at full rate", by count, not by time.
AFTER_SWITCH_SAMPLES = 2000
# The longest a live reader waited for the next sample; the old writer's replacement cost a second or more.
MAX_ARRIVAL_WAIT_S = 1.0


def test_a_killed_reliable_reader_on_the_ground_does_not_stall_the_link_for_the_others(procs, domains, peers,
                                                                                   tmp_path):
    """A reliable reader killed with SIGKILL (here the recorder on the ground domain) acknowledges nothing until
    DDS drops it at the end of its 50 s lease, and RustDDS holds the relay's writer's send window (8192 samples)
    for it. The relay's writer takes a reader silent for `dead_reader_timeout_s` for dead, creates a standby
    writer at once, and switches to it when the window is full: a live rclpy reader on the ground loses nothing.

    Every sample is named by its send time, so what the live reader missed is counted, not guessed from a time
    window. The depths (publisher, relay, subscriber) are deep enough that a slow Python callback or a stalled
    task loses nothing either: a loss here is the relay's writer's."""
    import os
    robot_domain, ground_domain = domains
    robot, ground = peers
    relay = procs.start("delay_relay", "--relay-config",
                        relay_config(tmp_path, robot_domain, ground_domain, qos_depth=1000))
    stream = float_array_stream(robot, ground, "/probe/telemetry_fast", pub_depth=1000, sub_depth=50000)
    run_streams([stream], rate_hz=200, settle_s=30, measure_s=0.5)
    recorder = procs.start("recorder", "--output", str(tmp_path / "bags"), domain=ground_domain)
    wait_for(lambda: "recording topic" in procs.log_of(recorder) and "/probe/telemetry_fast" in procs.log_of(recorder)
             or recorder.poll() is not None, 30, "the ground recorder recording /probe/telemetry_fast")
    assert recorder.poll() is None, procs.log_of(recorder)
    run_streams([stream], rate_hz=1000, settle_s=5, measure_s=1.0)

    os.kill(recorder.pid, signal.SIGKILL)
    recorder.wait(timeout=5)
    sent_at: list[float] = []
    # The stream goes on at up to 1 kHz until the relay has switched writers, and for AFTER_SWITCH_SAMPLES more.
    switch_seen_at = None
    next_look = time.monotonic()
    for _ in paced(1000):
        if switch_seen_at is not None and len(sent_at) - switch_seen_at >= AFTER_SWITCH_SAMPLES:
            break
        sent_at.append(stream.publish())
        if switch_seen_at is None and time.monotonic() >= next_look:
            # Counted in samples, not seconds: how fast Python publishes depends on the machine's load. Below about
            # 170 Hz the dead reader's lease (50 s) ends before it has filled the window.
            assert len(sent_at) < 3 * WINDOW, \
                f"{len(sent_at)} samples in {sent_at[-1] - sent_at[0]:.0f} s after the kill and the relay has not " \
                "switched writers\n" + procs.log_of(relay)
            next_look += 0.1
            if SWITCHED in procs.log_of(relay):
                switch_seen_at = len(sent_at)

    def arrived() -> set[float]:
        with ground.lock:
            return {sent for sent, _ in stream.samples}
    # The last sample is due one delay after it was sent; a slow subscriber callback gets 30 s more to catch up.
    wait_for(lambda: sent_at[-1] in arrived(), DOWNLINK_DELAY_S + 30, "the last sample sent after the kill")
    assert relay.poll() is None, procs.log_of(relay)
    log = procs.log_of(relay)
    switch_lines = [line for line in log.splitlines() if SWITCHED in line]
    assert all("standby=true" in line for line in switch_lines), \
        "the window was full before a standby writer was ready\n" + "\n".join(switch_lines)

    got = arrived()
    runs = missing_runs(sent_at, got)
    with ground.lock:
        arrivals = sorted(sent + lat for sent, lat in stream.samples if sent >= sent_at[0])
    longest_gap = max((run_length_s(sent_at, r) for r in runs), default=0.0)
    longest_wait = max((b - a for a, b in zip(arrivals, arrivals[1:])), default=0.0)
    print(f"after the kill: {len(sent_at)} sent at {len(sent_at) / (sent_at[-1] - sent_at[0]):.0f} Hz, "
          f"{len(sent_at) - sum(b - a + 1 for a, b in runs)} received, {len(runs)} missing run(s), longest "
          f"{1e3 * longest_gap:.0f} ms; longest wait between two arrivals {1e3 * longest_wait:.0f} ms; "
          f"{len(switch_lines)} switch(es)")
    where = [f"{b - a + 1} sample(s) sent {sent_at[a] - sent_at[0]:.2f} s after the kill" for a, b in runs[:10]]
    # What was lost around the kill: nothing (docs/dds-notes.md).
    assert not runs, f"the live reader missed {sum(b - a + 1 for a, b in runs)} samples, longest run " \
        f"{1e3 * longest_gap:.0f} ms: " + "; ".join(where)
    # Back at full rate after the switch: every sample sent since arrived (above), and none waited in a stall.
    assert len(sent_at) - switch_seen_at >= AFTER_SWITCH_SAMPLES
    assert longest_wait < MAX_ARRIVAL_WAIT_S, f"the live reader waited {longest_wait:.2f} s for a sample"
