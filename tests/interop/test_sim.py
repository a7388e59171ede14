"""joint_state_sim against a real rclpy node (Kilted, Fast DDS): graph, rates, latched URDF, trajectories,
parameters."""
import time
import xml.etree.ElementTree as ET

import pytest
from conftest import REPO, spin_for, spin_until, wait_for

URDF_JOINTS = [j.get("name") for j in ET.parse(REPO / "config" / "hoap3.urdf").getroot().iter("joint")
               if j.get("type") == "revolute"]

EXPECTED_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    "/odom": "nav_msgs/msg/Odometry",
    "/initialpose": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/joint_trajectory_status": "rcp_msgs/msg/TrajectoryStatus",
    "/detections": "rcp_msgs/msg/ObjectDetections",
    "/sim/ground_truth": "geometry_msgs/msg/PoseStamped",
}


@pytest.fixture
def sim(procs, domain_id):
    return procs.start("joint_state_sim", domain=domain_id)


def latest_joint_states(node):
    from sensor_msgs.msg import JointState
    box = {"msgs": [], "times": []}

    def cb(m):
        box["msgs"].append(m)
        box["times"].append(time.monotonic())
    node.create_subscription(JointState, "/joint_states", cb, 50)
    return box


def test_graph_shows_the_node_and_its_topics_with_exact_types(sim, rclpy_node):
    spin_until(rclpy_node, lambda: ("joint_state_sim", "/") in rclpy_node.get_node_names_and_namespaces(), 20,
               "/joint_state_sim in the graph")

    def all_topics():
        found = dict(rclpy_node.get_topic_names_and_types())
        return all(t in found and ty in found[t] for t, ty in EXPECTED_TOPICS.items())
    spin_until(rclpy_node, all_topics, 20, "every simulator topic with its type")
    pubs = {t for t, _ in rclpy_node.get_publisher_names_and_types_by_node("joint_state_sim", "/")}
    assert {"/joint_states", "/tf", "/odom", "/robot_description"} <= pubs


def test_joint_states_arrive_at_100_hz_or_more_with_the_urdf_joint_names(sim, rclpy_node):
    box = latest_joint_states(rclpy_node)
    spin_until(rclpy_node, lambda: len(box["msgs"]) >= 5, 20, "first /joint_states")
    start = len(box["times"])
    t0 = time.monotonic()
    spin_until(rclpy_node, lambda: time.monotonic() - t0 > 3.0, 10, "3 s of /joint_states")
    times = box["times"][start:]
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert rate >= 100.0, f"/joint_states at {rate:.1f} Hz"
    msg = box["msgs"][-1]
    assert sorted(msg.name) == sorted(URDF_JOINTS)
    assert len(msg.name) == 28 and len(msg.position) == 28


def test_a_late_joiner_gets_the_latched_robot_description_and_pinocchio_loads_it(sim, rclpy_node):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    import pinocchio

    # Join late: after the simulator has published its description, which it does before its first joint state.
    box = latest_joint_states(rclpy_node)
    spin_until(rclpy_node, lambda: box["msgs"], 20, "/joint_states (the description went out before them)")
    got = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    rclpy_node.create_subscription(String, "/robot_description", lambda m: got.append(m.data), qos)
    spin_until(rclpy_node, lambda: got, 20, "latched /robot_description")
    model = pinocchio.buildModelFromXML(got[0])
    assert model.nq == 28
    assert {model.names[i] for i in range(1, model.njoints)} == set(URDF_JOINTS)


def send_trajectory(node, joints, positions, duration_s):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    pub = node.create_publisher(JointTrajectory, "/joint_trajectory", 10)
    spin_until(node, lambda: pub.get_subscription_count() > 0, 20, "the simulator's /joint_trajectory subscription")
    # Data flows about a second after matching between Fast DDS and RustDDS: publish until the joints move.
    msg = JointTrajectory()
    msg.joint_names = joints
    pt = JointTrajectoryPoint()
    pt.positions = positions
    pt.time_from_start = Duration(sec=int(duration_s), nanosec=int((duration_s % 1) * 1e9))
    msg.points = [pt]
    return pub, msg


def test_a_published_trajectory_moves_the_joints(sim, rclpy_node):
    box = latest_joint_states(rclpy_node)
    pub, msg = send_trajectory(rclpy_node, ["head_pan", "l_elbow"], [0.5, -0.8], 0.5)

    def moved():
        if not box["msgs"]:
            return False
        m = box["msgs"][-1]
        pos = dict(zip(m.name, m.position))
        return abs(pos["head_pan"] - 0.5) < 1e-3 and abs(pos["l_elbow"] + 0.8) < 1e-3
    deadline = time.monotonic() + 20
    while not moved():
        assert time.monotonic() < deadline, "joints never reached the trajectory's end"
        pub.publish(msg)
        spin_for(rclpy_node, 1.0)
        t = time.monotonic()
        spin_until(rclpy_node, lambda: moved() or time.monotonic() - t > 1.0, 5, "motion")
    # Other joints held still.
    pos = dict(zip(box["msgs"][-1].name, box["msgs"][-1].position))
    assert abs(pos["r_elbow"]) < 1e-9


def test_an_out_of_limit_trajectory_is_rejected_and_nothing_moves(procs, sim, rclpy_node):
    box = latest_joint_states(rclpy_node)
    pub, msg = send_trajectory(rclpy_node, ["head_pan"], [3.0], 1.0)
    deadline = time.monotonic() + 20
    while "trajectory rejected" not in procs.log_of(sim):
        assert time.monotonic() < deadline, "no rejection in the simulator's log"
        pub.publish(msg)
        t = time.monotonic()
        spin_until(rclpy_node, lambda: time.monotonic() - t > 0.5, 5, "spin")
    log = procs.log_of(sim)
    assert "head_pan" in log and "outside its limits" in log
    pos = dict(zip(box["msgs"][-1].name, box["msgs"][-1].position))
    assert pos["head_pan"] == 0.0


def call(node, client, request, what):
    spin_until(node, lambda: client.service_is_ready(), 20, f"{what} service")
    fut = client.call_async(request)
    spin_until(node, fut.done, 20, f"{what} response")
    return fut.result()


def test_parameters_can_be_read_and_set_over_the_parameter_services(sim, rclpy_node):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    get = rclpy_node.create_client(GetParameters, "/joint_state_sim/get_parameters")
    setp = rclpy_node.create_client(SetParameters, "/joint_state_sim/set_parameters")
    r = call(rclpy_node, get, GetParameters.Request(names=["rate_hz", "camera_range_m"]), "get_parameters")
    assert r.values[0].type == ParameterType.PARAMETER_DOUBLE and r.values[0].double_value == 200.0
    assert r.values[1].double_value == 1.5

    def set_double(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return call(rclpy_node, setp, SetParameters.Request(parameters=[p]), "set_parameters").results[0]

    ok = set_double("camera_range_m", 2.5)
    assert ok.successful, ok.reason
    r = call(rclpy_node, get, GetParameters.Request(names=["camera_range_m"]), "get_parameters")
    assert r.values[0].double_value == 2.5
    bad = set_double("camera_range_m", -1.0)
    assert not bad.successful and "camera_range_m" in bad.reason
    wrong_type = Parameter(name="rate_hz", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="x"))
    res = call(rclpy_node, setp, SetParameters.Request(parameters=[wrong_type]), "set_parameters").results[0]
    assert not res.successful


def test_sigint_takes_the_node_off_the_graph_at_once(procs, sim, rclpy_node):
    import signal
    spin_until(rclpy_node, lambda: ("joint_state_sim", "/") in rclpy_node.get_node_names_and_namespaces(), 20,
               "/joint_state_sim in the graph")
    sim.send_signal(signal.SIGINT)
    assert sim.wait(timeout=15) == 0, procs.log_of(sim)
    # Every DDS endpoint left before its participant: RustDDS logs an endpoint dropped later at ERROR.
    errors = [line for line in procs.log_of(sim).splitlines() if " ERROR " in line]
    assert not errors, errors
    # A node that dies silently lingers until its DDS lease runs out (20 s and more); a clean exit says goodbye.
    spin_until(rclpy_node, lambda: ("joint_state_sim", "/") not in rclpy_node.get_node_names_and_namespaces(), 8,
               "/joint_state_sim gone from the graph")


def test_a_killed_reliable_subscriber_does_not_stall_the_telemetry_for_the_others(procs, domain_id, tmp_path,
                                                                                request):
    """A reliable subscriber killed with SIGKILL (here the recorder, which subscribes to everything reliably)
    acknowledges nothing until DDS drops it at the end of its 50 s lease, and RustDDS holds a reliable writer's
    send window for it: at 4x the simulator's /joint_states (800 samples/s) would stop for everyone about 10 s
    after the kill, for about 40 s. The simulator replaces a writer stalled for a second, so a live rclpy
    subscriber sees at most a short gap."""
    import os
    import signal
    sim = procs.start("joint_state_sim", "--time-scale", "4", domain=domain_id)
    recorder = procs.start("recorder", "--output", str(tmp_path / "bags"), domain=domain_id)
    wait_for(lambda: "recorder up" in procs.log_of(recorder) or recorder.poll() is not None, 30, "the recorder up")
    assert recorder.poll() is None, procs.log_of(recorder)
    wait_for(lambda: "/joint_states" in procs.log_of(recorder), 30, "the recorder recording /joint_states")
    node = request.getfixturevalue("rclpy_node")
    box = latest_joint_states(node)
    spin_until(node, lambda: len(box["times"]) > 100, 30, "/joint_states")
    os.kill(recorder.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    spin_until(node, lambda: time.monotonic() - t_kill > 25, 30, "25 s after the kill")
    times = [t for t in box["times"] if t > t_kill]
    assert times, "no /joint_states after the kill"
    gaps = [b - a for a, b in zip([t_kill] + times, times + [time.monotonic()])]
    assert max(gaps) < 3.0, f"/joint_states stopped for {max(gaps):.1f} s after the recorder was killed"
    assert "writer replaced" in procs.log_of(sim), procs.log_of(sim)[-3000:]
