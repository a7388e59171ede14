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


def relay_config(tmp_path, robot: int, ground: int) -> str:
    path = tmp_path / "relay.yaml"
    path.write_text(f"""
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

    def __init__(self, pub_peer: RclpyPeer, sub_peer: RclpyPeer, msg_type, topic: str, stamp, read_stamp):
        self.latencies: list[float] = []
        self.samples: list[tuple[float, float]] = []  # (send time, latency)
        self.received = 0
        self.pub_peer, self.stamp, self.read_stamp = pub_peer, stamp, read_stamp
        self.msg_type = msg_type
        self.pub = pub_peer.node.create_publisher(msg_type, topic, 10)
        sub_peer.node.create_subscription(msg_type, topic, self._on_sample, 100)

    def _on_sample(self, msg):
        now = time.monotonic()
        sent = self.read_stamp(msg)
        self.latencies.append(now - sent)
        self.samples.append((sent, now - sent))
        self.received += 1

    def publish(self):
        msg = self.msg_type()
        self.stamp(msg, time.monotonic())
        self.pub.publish(msg)


def float_array_stream(pub_peer, sub_peer, topic):
    from std_msgs.msg import Float64MultiArray

    def stamp(m, t):
        m.data = [t, 1.0, 2.0, 3.0]

    return Stream(pub_peer, sub_peer, Float64MultiArray, topic, stamp, lambda m: m.data[0])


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


def test_a_killed_reliable_reader_on_the_ground_does_not_stall_the_link_for_the_others(procs, domains, peers,
                                                                                   tmp_path):
    """A reliable reader killed with SIGKILL (here the recorder on the ground domain) acknowledges nothing until
    DDS drops it at the end of its 50 s lease, and RustDDS holds the relay's writer's send window (8192 samples)
    for it. The relay's writers never wait for room (a wait would hold up the link thread, and so every topic of
    the direction) and replace a writer whose every write has failed for a second: a live rclpy reader on the
    ground sees one short gap, then the stream again at full rate."""
    import os
    robot_domain, ground_domain = domains
    robot, ground = peers
    relay = procs.start("delay_relay", "--relay-config", relay_config(tmp_path, robot_domain, ground_domain))
    stream = float_array_stream(robot, ground, "/probe/telemetry_fast")
    run_streams([stream], rate_hz=200, settle_s=30, measure_s=0.5)
    recorder = procs.start("recorder", "--output", str(tmp_path / "bags"), domain=ground_domain)
    wait_for(lambda: "recording topic" in procs.log_of(recorder) and "/probe/telemetry_fast" in procs.log_of(recorder)
             or recorder.poll() is not None, 30, "the ground recorder recording /probe/telemetry_fast")
    assert recorder.poll() is None, procs.log_of(recorder)
    run_streams([stream], rate_hz=1000, settle_s=5, measure_s=1.0)
    os.kill(recorder.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    # At about 1 kHz the dead reader's window is full some 8192 samples (8-10 s) after the kill; 22 s covers the
    # stall, the replacement and a stretch at full rate after it.
    sent_at: list[float] = []
    while time.monotonic() - t_kill < 22:
        stream.publish()
        sent_at.append(time.monotonic())
        time.sleep(0.001)
    last = [t for t in sent_at if t >= sent_at[-1] - 5.0]

    def arrived_late():
        with ground.lock:
            return sum(1 for sent, _ in stream.samples if sent >= sent_at[-1] - 5.0)
    # The last samples are due one delay after they were sent; give them that and some (judged below).
    deadline = time.monotonic() + DOWNLINK_DELAY_S + 5.0
    while time.monotonic() < deadline and arrived_late() < len(last):
        time.sleep(0.05)
    assert relay.poll() is None, procs.log_of(relay)
    log = procs.log_of(relay)
    assert "writer replaced" in log, "the dead reader never filled the window: the test did not test anything\n" + log
    with robot.lock, ground.lock:
        arrivals = sorted(sent + lat for sent, lat in stream.samples if sent >= t_kill)
        got_late = [sent for sent, _ in stream.samples if sent >= sent_at[-1] - 5.0]
    # The last sample sent is due one delay after it was sent: a stream that stopped early ends in a gap too.
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:] + [sent_at[-1] + DOWNLINK_DELAY_S])]
    print(f"after the kill: {len(sent_at)} sent, {len(arrivals)} received, longest gap {max(gaps):.2f} s")
    assert max(gaps) < 2.5, f"the live reader waited {max(gaps):.2f} s for a sample"
    assert len(got_late) >= 0.9 * len(last), f"only {len(got_late)} of the last {len(last)} samples arrived"
