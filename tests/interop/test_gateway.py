"""rcp_gateway as a ROS 2 node, against the simulator and a real rclpy node (Kilted, Fast DDS): RCP over TCP on a
free port, answers from /odom and /joint_states, POSITION as /initialpose, parameters over the simulator's
parameter services, object notifications from /detections, motions with and without a planner, and the dialogue
topics in the ROS graph."""
import math
import socket
import time

import pytest
from conftest import BIN_DIR, free_tcp_port, spin_until, wait_for, wait_listening
from rcp_client import RcpClient

ROBOT_TIMEOUT_S = 2.0          # the gateway config the fixture writes
CONFIDENCE_SCALE_M = 0.25      # rcp_common::estimate: confidence = exp(-sigma / scale)
SECRET = "moon-test"           # given through RCP_GATEWAY_SECRET_OPERATOR


def sigma_of(confidence: float) -> float:
    """The position standard deviation of a confidence (rcp_common::estimate: confidence = exp(-sigma / 0.25))."""
    return 100.0 if confidence <= 0 else min(-0.25 * math.log(min(confidence, 1.0)), 100.0)


def confidence_of(cov) -> float:
    return math.exp(-math.sqrt(max(cov[0], 0.0) + max(cov[7], 0.0)) / CONFIDENCE_SCALE_M)


class Gateway:
    def __init__(self, procs, domain, port, proc):
        self.procs, self.domain, self.port, self.proc = procs, domain, port, proc
        self.clients = []

    def client(self) -> RcpClient:
        c = RcpClient("127.0.0.1", self.port)
        self.clients.append(c)
        return c

    def operator(self) -> RcpClient:
        c = self.client()
        assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert c.call("CONTROL BEGIN", 10).endswith("COMPLETED")
        return c


def start_gateway(procs, domain_id, tmp_path, *, sim=True, config_text=""):
    if sim:
        procs.start("joint_state_sim", domain=domain_id)
    config = tmp_path / "gateway.yaml"
    config.write_text(f"robot_timeout_s: {ROBOT_TIMEOUT_S}\ncancel_timeout_s: 5.0\n{config_text}")
    port = free_tcp_port()
    proc = procs.start("rcp_gateway", "--listen", f"127.0.0.1:{port}", "--gateway-config", str(config),
                       domain=domain_id, env={"RCP_GATEWAY_SECRET_OPERATOR": SECRET})
    wait_listening(procs, proc, port, 20, f"rcp_gateway accepting on port {port}")
    return Gateway(procs, domain_id, port, proc)


@pytest.fixture
def gateway(procs, domain_id, tmp_path):
    g = start_gateway(procs, domain_id, tmp_path)
    yield g
    for c in g.clients:
        c.close()


class Latest:
    """The newest /odom and /joint_states as rclpy receives them."""

    def __init__(self, node):
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        self.odom = None
        self.joints = None
        node.create_subscription(Odometry, "/odom", lambda m: setattr(self, "odom", m), 10)
        node.create_subscription(JointState, "/joint_states", lambda m: setattr(self, "joints", m), 10)


def wait_answer(c: RcpClient, line: str, pred, timeout: float, what: str) -> str:
    """Repeats an immediate command until its answer satisfies `pred` (data arrive asynchronously)."""
    deadline = time.monotonic() + timeout
    while True:
        answer = c.call(line, 10)
        if pred(answer):
            return answer
        assert time.monotonic() < deadline, f"{what}: last answer {answer!r}"
        time.sleep(0.1)


def position_of(answer: str) -> tuple[float, float, float]:
    words = answer.split()
    assert words[3:5] == ["COMPLETED", "POSITION"], answer
    return float(words[5]), float(words[6]), float(words[7])


def test_the_node_its_dialogue_topics_and_its_action_clients_are_in_the_graph(gateway, rclpy_node):
    node = rclpy_node
    spin_until(node, lambda: ("rcp_gateway", "/") in node.get_node_names_and_namespaces(), 20, "/rcp_gateway in the graph")

    def published():
        return dict(node.get_publisher_names_and_types_by_node("rcp_gateway", "/"))
    spin_until(node, lambda: {"/rcp/transcript", "/rcp/notifications", "/initialpose"} <= published().keys(), 20,
               "the gateway's publishers")
    pubs = published()
    assert pubs["/rcp/transcript"] == ["rcp_msgs/msg/RcpLine"]
    assert pubs["/rcp/notifications"] == ["rcp_msgs/msg/Notification"]
    assert pubs["/initialpose"] == ["geometry_msgs/msg/PoseWithCovarianceStamped"]
    # Discovered one endpoint at a time, as the publishers: waited for, not read once.
    subscribed = lambda: dict(node.get_subscriber_names_and_types_by_node("rcp_gateway", "/")).keys()
    spin_until(node, lambda: {"/odom", "/joint_states", "/detections", "/joint_trajectory_status", "/link_state"}
               <= subscribed(), 20, "the gateway's subscriptions")
    from rclpy.action import get_action_client_names_and_types_by_node
    wanted = {"/gait_planner/walk", "/gait_planner/turn", "/gait_planner/goto",
              "/arm_planner/grab", "/arm_planner/drop", "/arm_planner/move_head"}
    spin_until(node, lambda: wanted <= {n for n, _ in get_action_client_names_and_types_by_node(node, "rcp_gateway", "/")},
               20, "the six action clients")
    types = dict(get_action_client_names_and_types_by_node(node, "rcp_gateway", "/"))
    assert types["/gait_planner/walk"] == ["rcp_msgs/action/Walk"]
    assert types["/arm_planner/grab"] == ["rcp_msgs/action/Grab"]


def test_greeting_connect_and_query_position_from_odom(gateway, rclpy_node):
    latest = Latest(rclpy_node)
    c = gateway.client()
    assert c.greeting.startswith("OK RCP"), c.greeting
    assert " BAD_SECRET " in c.call("CONNECT operator hoap3", 10), "the environment's secret replaces the shipped one"
    assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
    spin_until(rclpy_node, lambda: latest.odom is not None, 20, "/odom")
    answer = wait_answer(c, "QUERY POSITION", lambda a: " COMPLETED POSITION " in a, 20, "a position estimate")
    x, y, conf = position_of(answer)
    seen = latest.odom
    spin_until(rclpy_node, lambda: latest.odom is not seen, 5, "an /odom newer than the answer")
    pose = latest.odom.pose
    assert abs(x - pose.pose.position.x) < 2e-3 and abs(y - pose.pose.position.y) < 2e-3, (answer, pose.pose.position)
    assert abs(conf - confidence_of(pose.covariance)) < 2e-3, (answer, list(pose.covariance[:8]))
    assert 0.0 < conf <= 1.0


def test_a_position_fix_becomes_initialpose_and_the_odometry_jumps(gateway, rclpy_node):
    latest = Latest(rclpy_node)
    spin_until(rclpy_node, lambda: latest.odom is not None, 20, "/odom")
    before = latest.odom.pose.pose.position
    assert abs(before.x - 1.25) > 0.5
    c = gateway.operator()
    # The fix is fused with the robot's own estimate by confidence (inverse variance): the reply gives the result.
    answer = c.call("POSITION 1.25 -0.3 0.8", 10)
    fx, fy, fconf = position_of(answer)
    e = latest.odom.pose.pose.position
    sa, sb = sigma_of(confidence_of(latest.odom.pose.covariance)), sigma_of(0.8)
    wa, wb = 1 / sa ** 2, 1 / sb ** 2
    assert abs(fx - (e.x * wa + 1.25 * wb) / (wa + wb)) < 2e-3 and abs(fy - (e.y * wa - 0.3 * wb) / (wa + wb)) < 2e-3, \
        (answer, e.x, e.y, sa)
    assert fconf >= 0.8, answer

    def jumped():
        p = latest.odom.pose.pose.position
        return abs(p.x - fx) < 2e-3 and abs(p.y - fy) < 2e-3
    spin_until(rclpy_node, jumped, 20, "/odom at the fused fix")
    assert abs(confidence_of(latest.odom.pose.covariance) - fconf) < 0.01, list(latest.odom.pose.covariance[:8])
    x, y, conf = position_of(wait_answer(c, "QUERY POSITION", lambda a: f" {fx:.3f} " in a, 10, "the fix read back"))
    assert (x, y) == (fx, fy) and abs(conf - fconf) < 0.01
    # An observer may not give fixes.
    o = gateway.client()
    o.call("CONNECT observer", 10)
    assert " FORBIDDEN " in o.call("POSITION 0 0 1", 10)


def test_the_robot_asks_the_controlling_session_for_a_fix_and_takes_the_answer(procs, domain_id, tmp_path, request):
    """Issue 16, item 6: below `position_query_below` the robot asks by itself; here the threshold is above the
    simulator's starting confidence, so it asks as soon as a session holds control, and a sure fix ends it."""
    g = start_gateway(procs, domain_id, tmp_path,
                      config_text="position_query_below: 0.999\nposition_query_interval_s: 2.0\n")
    # The Fast DDS participant joins after the project's two have started (the rclpy_node fixture's note).
    rclpy_node = request.getfixturevalue("rclpy_node")
    latest = Latest(rclpy_node)
    spin_until(rclpy_node, lambda: latest.odom is not None, 20, "/odom")
    try:
        observer = g.client()
        observer.call("CONNECT observer", 10)
        c = g.operator()
        asked = c.wait_line(lambda l: l.startswith("QUERY POSITION"), 10, "the robot's question")
        x, y, conf = (float(v) for v in asked.split()[2:])
        assert conf < 0.999, asked
        e = latest.odom.pose
        assert abs(x - e.pose.position.x) < 2e-3 and abs(y - e.pose.position.y) < 2e-3, (asked, e.pose.position)
        # Asked again after the interval while unsure: the robot does not give up on an operator who is silent.
        n = len(c.all_lines())
        c.wait_line(lambda l: l.startswith("QUERY POSITION"), 10, "the question asked again", since=n)
        # A sure fix answers it: fused with the estimate (confidence 1 wins outright), and the robot asks no more.
        answer = c.call("POSITION 0.2 0.05 1.0", 10)
        assert position_of(answer) == (0.2, 0.05, 1.0), answer
        spin_until(rclpy_node, lambda: abs(latest.odom.pose.pose.position.x - 0.2) < 2e-3, 20, "/odom at the fix")
        settled = len(c.all_lines())
        time.sleep(3 * 2.0)  # three intervals of the robot's questions
        assert not any(l.startswith("QUERY POSITION") for l in c.all_lines()[settled:]), c.all_lines()[settled:]
        assert not any(l.startswith("QUERY POSITION") for l in observer.all_lines()), "only the controller is asked"
    finally:
        for client in g.clients:
            client.close()


def test_query_sensor_lists_labels_and_reads_a_joint_the_simulator_moved(gateway, rclpy_node):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    latest = Latest(rclpy_node)
    c = gateway.client()
    c.call("CONNECT observer", 10)
    listing = c.call("QUERY SENSOR", 10)
    assert " COMPLETED SENSORS [" in listing, listing
    labels = listing.split("[", 1)[1].rstrip("]").split(", ")
    assert labels[:6] == ["odom", "imu", "velocity", "detections", "trajectory", "link"]
    assert "joint.head_pan" in labels and "joint.l_knee" in labels and len([l for l in labels if l.startswith("joint.")]) == 28
    assert " UNKNOWN_SENSOR " in c.call("QUERY SENSOR no_such_sensor", 10)

    pub = rclpy_node.create_publisher(JointTrajectory, "/joint_trajectory", 10)
    spin_until(rclpy_node, lambda: pub.get_subscription_count() > 0, 20, "the simulator's /joint_trajectory")
    msg = JointTrajectory()
    msg.joint_names = ["head_pan"]
    pt = JointTrajectoryPoint()
    pt.positions = [0.4]
    pt.time_from_start = Duration(sec=0, nanosec=300_000_000)
    msg.points = [pt]

    def head_pan():
        if latest.joints is None:
            return None
        return dict(zip(latest.joints.name, latest.joints.position)).get("head_pan")
    deadline = time.monotonic() + 20
    while head_pan() is None or abs(head_pan() - 0.4) > 1e-3:
        assert time.monotonic() < deadline, "the head never turned"
        pub.publish(msg)
        t = time.monotonic()
        spin_until(rclpy_node, lambda: time.monotonic() - t > 0.5, 5, "spin")
    expected = math.degrees(0.4)
    answer = wait_answer(c, "QUERY SENSOR [joint.head_pan, odom]", lambda a: f"joint.head_pan {expected:.2f} " in a, 10,
                         "head_pan read through the gateway")
    assert "; SENSOR odom " in answer, answer
    assert wait_answer(c, "QUERY SENSOR trajectory", lambda a: "SUCCEEDED" in a, 10, "the trajectory's status")


def get_sim_param(node, name):
    from rcl_interfaces.srv import GetParameters
    client = node.create_client(GetParameters, "/joint_state_sim/get_parameters")
    spin_until(node, client.service_is_ready, 20, "/joint_state_sim/get_parameters")
    fut = client.call_async(GetParameters.Request(names=[name]))
    spin_until(node, fut.done, 20, "get_parameters answer")
    return fut.result().values[0].double_value


def test_query_param_and_set_change_the_simulators_real_parameter(gateway, rclpy_node):
    c = gateway.operator()
    assert c.call("QUERY PARAM camera_range", 10).endswith("COMPLETED PARAM camera_range 1.5")
    assert get_sim_param(rclpy_node, "camera_range_m") == 1.5
    assert c.call("SET camera_range 2.75", 10).endswith("COMPLETED PARAM camera_range 2.75")
    assert get_sim_param(rclpy_node, "camera_range_m") == 2.75
    assert c.call("QUERY PARAM camera_range", 10).endswith("COMPLETED PARAM camera_range 2.75")
    assert " OUT_OF_RANGE " in c.call("SET camera_range 500", 10)
    assert " BAD_VALUE " in c.call("SET camera_range far", 10)
    assert " UNKNOWN_PARAM " in c.call("QUERY PARAM no_such_param", 10)
    assert get_sim_param(rclpy_node, "camera_range_m") == 2.75


def test_an_object_coming_into_view_and_leaving_it_is_notified_once(gateway, rclpy_node):
    c = gateway.operator()
    assert "OBJECT" in c.call("SUBSCRIBE OBJECT", 10)
    start = len(c.all_lines())
    # The antenna stands 2.2 m ahead: out of the default 1.5 m camera range, inside 3 m.
    c.call("SET camera_range 3.0", 10)
    try:
        c.wait_line(lambda l: l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna) "), 20, "antenna detected", since=start)
    except AssertionError as e:
        raise AssertionError(f"{e}\n{gateway.procs.log_of(gateway.proc)[-3000:]}") from None
    assert wait_answer(c, "QUERY SENSOR object.antenna", lambda a: " VISIBLE " in a, 10, "the antenna visible")
    c.call("SET camera_range 1.0", 10)
    c.wait_line(lambda l: l == "NOTIFY OBJECT LOST OBJECT(antenna)", 10, "antenna lost", since=start)
    time.sleep(1.0)  # a window for a flapping repeat to show up, not a wait for a condition
    lines = c.all_lines()[start:]
    assert sum(l.startswith("NOTIFY OBJECT DETECTED OBJECT(antenna)") for l in lines) == 1, lines
    assert sum(l == "NOTIFY OBJECT LOST OBJECT(antenna)" for l in lines) == 1, lines


def test_a_motion_with_no_planner_running_is_unavailable_within_the_timeout(gateway):
    c = gateway.operator()
    t0 = time.monotonic()
    cid, last = c.motion("MOVE WALKING FORWARD 2 STEPS", ROBOT_TIMEOUT_S + 10)
    elapsed = time.monotonic() - t0
    assert last.startswith(f"KO COMMAND {cid} UNAVAILABLE "), last
    assert elapsed < ROBOT_TIMEOUT_S + 1.5, f"answered after {elapsed:.2f} s"
    assert c.replies(cid)[0] == f"OK COMMAND {cid} QUEUED"
    # Same for the arm planner's service and a node's parameters: bounded, never a hang.
    t0 = time.monotonic()
    assert " UNAVAILABLE " in c.call("QUERY PARAM step_length", ROBOT_TIMEOUT_S + 10)
    assert time.monotonic() - t0 < ROBOT_TIMEOUT_S + 1.5
    _, last = c.motion("MOVE HEAD LEFT 10 DEGREES", ROBOT_TIMEOUT_S + 10)
    assert " UNAVAILABLE " in last, last


def test_walking_goes_through_the_gait_planner(gateway, rclpy_node):
    if not (BIN_DIR / "gait_planner").exists():
        pytest.skip("no gait_planner binary")
    from geometry_msgs.msg import PoseStamped
    truth = {}
    rclpy_node.create_subscription(PoseStamped, "/sim/ground_truth", lambda m: truth.__setitem__("now", m.pose), 10)
    gait = gateway.procs.start("gait_planner", domain=gateway.domain)
    from rclpy.action import get_action_names_and_types
    spin_until(rclpy_node, lambda: "/gait_planner/walk" in {n for n, _ in get_action_names_and_types(rclpy_node)}, 30,
               "the walk action server")
    spin_until(rclpy_node, lambda: "now" in truth, 20, "ground truth")
    x0 = truth["now"].position.x
    c = gateway.operator()
    c.call("SUBSCRIBE PROGRESS", 10)
    # The planner needs joint states before it accepts a goal; a first refusal while it connects is retried.
    deadline = time.monotonic() + 30
    while True:
        cid, last = c.motion("MOVE WALKING FORWARD 2 STEPS", 60)
        if last.endswith("COMPLETED") or " COMPLETED " in last or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    replies = c.replies(cid)
    assert replies[0] == f"OK COMMAND {cid} QUEUED", replies
    assert replies[1] == f"OK COMMAND {cid} STARTED", (replies, gateway.procs.log_of(gait))
    assert replies[-1].startswith(f"OK COMMAND {cid} COMPLETED"), (replies, gateway.procs.log_of(gait))
    assert any(l.startswith(f"NOTIFY PROGRESS {cid} ") for l in c.all_lines()), c.all_lines()[-20:]
    seen = truth["now"]
    spin_until(rclpy_node, lambda: truth["now"] is not seen, 5, "ground truth after the walk")
    assert 0.07 < truth["now"].position.x - x0 < 0.13, (x0, truth["now"].position.x)


def test_a_goal_the_planner_never_answered_does_not_hold_up_its_restarted_successor(gateway, rclpy_node):
    """A planner frozen then killed after a goal was sent never answers it; the gateway says UNAVAILABLE and, in
    case a slow planner still accepts, watches for a late answer. The next goal for the same action must not
    wait behind that watch: the restarted planner's own answer comes back at once."""
    if not (BIN_DIR / "gait_planner").exists():
        pytest.skip("no gait_planner binary")
    import os
    import signal
    from rclpy.action import get_action_names_and_types
    procs = gateway.procs
    gait = procs.start("gait_planner", domain=gateway.domain)
    spin_until(rclpy_node, lambda: "/gait_planner/walk" in {n for n, _ in get_action_names_and_types(rclpy_node)}, 30,
               "the walk action server")
    c = gateway.operator()
    # A walk that works first: the gateway has matched the planner's action (and the planner has joint states).
    t0 = time.monotonic()
    while True:
        cid, last = c.motion("MOVE WALKING FORWARD 1 STEPS", 60)
        if " COMPLETED" in last:
            break
        assert time.monotonic() - t0 < 30, f"no walk before the freeze: {last}"
        time.sleep(0.5)
    os.kill(gait.pid, signal.SIGSTOP)
    cid, last = c.motion("MOVE WALKING FORWARD 1 STEPS", ROBOT_TIMEOUT_S + 10)
    # Frozen, it stopped beating: the gateway waits its robot timeout for it to come back, then names it.
    assert last.startswith(f"KO COMMAND {cid} UNAVAILABLE /gait_planner stopped: no heartbeat for "), last
    os.kill(gait.pid, signal.SIGKILL)
    gait.wait(timeout=10)
    procs.start("gait_planner", domain=gateway.domain)
    # The new planner answers (a walk, or its own refusal while its first /joint_states are on the way); before,
    # the gateway held the action for the old goal's late answer (two minutes) and said UNAVAILABLE meanwhile.
    t0 = time.monotonic()
    while True:
        cid, last = c.motion("MOVE WALKING FORWARD 1 STEPS", 60)
        if " UNAVAILABLE " not in last:
            break
        assert time.monotonic() - t0 < 30, f"still unavailable after {time.monotonic() - t0:.0f} s: {last}"
    assert " COMPLETED" in last or "/gait_planner/walk failed" in last, last
