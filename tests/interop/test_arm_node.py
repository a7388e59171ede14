"""The arm planner node (/arm_planner) against the simulator, observed by real peers: rclpy reads /joint_states,
/sim/ground_truth and the node's parameters, Pinocchio computes where the hands are, and the project's
scriptable client (nodes/arm_planner/examples/arm_client.rs) drives the actions and the service (rclpy has no
rcp_msgs types) and prints the simulator's object truth (/sim/object_poses, tf2_msgs, which rclpy cannot decode
here).

Scenario: the lunar one, with the antenna moved into the small region in front of the chest where both HOAP-3
arms reach, for the robot as it starts (standing straight, no walking needed), and a rock behind the robot that
the camera cannot see.
"""
import json
import math
import os
import queue
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from conftest import BIN_DIR, CONFIG, REPO, binary, wait_for

URDF = CONFIG / "hoap3.urdf"
# In base_link, straight ahead of the chest between the hands: both arms reach it (the library's own tests and
# tests/interop/test_arm.py establish it).
BOTH_ARMS_BASE = np.array([0.09, 0.0, 0.09])
PHASES = ["approach", "pre_grasp", "close", "lift", "retreat"]


def pinocchio_model():
    import pinocchio as pin
    model = pin.buildModelFromUrdf(str(URDF))
    return pin, model, model.createData()


def start_posture():
    """Pelvis height and head camera position of the robot as the simulator starts it (all joints zero, soles
    on the floor), from Pinocchio."""
    pin, model, data = pinocchio_model()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    sole = data.oMf[model.getFrameId("l_sole")].translation
    camera = data.oMf[model.getFrameId("head_camera")].translation
    pelvis_z = -sole[2]
    return pelvis_z, camera + np.array([0.0, 0.0, pelvis_z])


def write_scenario(tmp_path):
    pelvis_z, camera_world = start_posture()
    grasp_world = BOTH_ARMS_BASE + np.array([0.0, 0.0, pelvis_z])
    scenario = yaml.safe_load((CONFIG / "lunar.yaml").read_text())
    objects = scenario["world"]["objects"]
    antenna = next(o for o in objects if o["id"] == "antenna")
    antenna["position_m"] = [float(grasp_world[0]), float(grasp_world[1]), 0.0]
    antenna["grasp_height_m"] = float(grasp_world[2])
    # The camera cannot look down steeply enough to see the top of a short object this close: a mast twice
    # the camera's height is in view from the start.
    antenna["size_m"] = [0.05, 0.05, float(2.0 * camera_world[2])]
    objects.append({"id": "rock", "kind": "graspable", "position_m": [-0.4, 0.0, 0.0], "yaw_rad": 0.0,
                    "size_m": [0.08, 0.08, 0.08], "grasp_height_m": 0.04, "colour_rgb": [120, 110, 100]})
    path = tmp_path / "lunar_arm.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    (tmp_path / "params.yaml").write_text((CONFIG / "params.yaml").read_text())
    return path, antenna


def example_binary(name: str):
    path = BIN_DIR / "examples" / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release -p arm_planner --example {name}`")
    return path


class ArmClient:
    """The scriptable client: one JSON command per line in, JSON lines out."""

    def __init__(self, domain: int, log_path):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG=os.environ.get("RCP_CLIENT_LOG", "warn"))
        self.log = open(log_path, "wb")
        self.proc = subprocess.Popen([str(example_binary("arm_client"))], env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.log, text=True, bufsize=1,
                                     start_new_session=True)
        self.lines: queue.Queue = queue.Queue()
        self.stash: dict = {}
        self.feedback: dict = {}
        self.other: dict = {}
        threading.Thread(target=self._read, daemon=True).start()
        first = self.next(40, "the client discovering /arm_planner")
        assert first["event"] == "ready", first

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(json.loads(line))

    def next(self, timeout: float, what: str):
        try:
            return self.lines.get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"timed out after {timeout:.0f}s waiting for {what}") from None

    def send(self, **cmd):
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()

    def wait(self, tag: str = "", timeout: float = 60):
        """The final line about the command tagged `tag` (untagged: the foreground one), with its feedback and
        other lines; lines about other tags are kept for their own wait."""
        box = self.stash.setdefault(tag, [])
        deadline = time.monotonic() + timeout
        while True:
            while box:
                line = box.pop(0)
                if line["event"] == "feedback":
                    self.feedback.setdefault(tag, []).append(line["feedback"])
                elif line["event"] == "cancel_sent":
                    self.other.setdefault(tag, []).append(line)
                else:
                    return line, self.feedback.pop(tag, []), self.other.pop(tag, [])
            line = self.next(max(0.1, deadline - time.monotonic()), f"the answer to the command tagged {tag!r}")
            self.stash.setdefault(line.get("tag", ""), []).append(line)

    def pump(self):
        """Files every line already printed under its tag."""
        while True:
            try:
                line = self.lines.get_nowait()
            except queue.Empty:
                return
            self.stash.setdefault(line.get("tag", ""), []).append(line)

    def call(self, timeout: float = 60, **cmd):
        """Sends a command and waits for it: (final line, feedback, other lines)."""
        self.send(**cmd)
        return self.wait(cmd.get("tag", ""), timeout)

    def close(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write('{"cmd": "quit"}\n')
                self.proc.stdin.flush()
                self.proc.wait(timeout=5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self.log.close()


class Observer:
    """rclpy subscriptions to /joint_states and /sim/ground_truth, spun on a thread."""

    def __init__(self, node):
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import JointState
        self.node = node
        self.joints = None
        self.base = None
        node.create_subscription(JointState, "/joint_states", self._joints, 10)
        node.create_subscription(PoseStamped, "/sim/ground_truth", self._base, 10)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _joints(self, m):
        self.joints = dict(zip(m.name, m.position))

    def _base(self, m):
        self.base = m.pose

    def _spin(self):
        while not self.stop.is_set():
            self.node.executor_for_test.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)

    def hand_world(self, frame: str):
        """Where the simulator's hand is: its true base pose composed with Pinocchio's forward kinematics of the
        joint states."""
        pin, model, data = pinocchio_model()
        q = pin.neutral(model)
        for name, value in self.joints.items():
            jid = model.getJointId(name)
            if jid < model.njoints:
                q[model.joints[jid].idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        local = data.oMf[model.getFrameId(frame)].translation
        p, o = self.base.position, self.base.orientation
        rot = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix()
        return np.array([p.x, p.y, p.z]) + rot @ local


@pytest.fixture
def rig(procs, domain_id, request, tmp_path):
    scenario, antenna = write_scenario(tmp_path)
    sim = procs.start("joint_state_sim", "--config", str(scenario), domain=domain_id)
    planner = procs.start("arm_planner", "--config", str(scenario), domain=domain_id)
    client = ArmClient(domain_id, tmp_path / "arm_client.log")
    observer = None
    try:
        # rclpy joins once the nodes are up and have found each other (the client saw the planner's actions,
        # which needs the simulator's /joint_states there too); conftest.rclpy_node says why.
        wait_for(lambda: client.call(cmd="truth")[0]["event"] == "truth", 30, "the simulator's truth at the client")
        rclpy_node = request.getfixturevalue("rclpy_node")
        observer = Observer(rclpy_node)
        try:
            wait_for(lambda: observer.joints and observer.base, 20, "/joint_states and /sim/ground_truth")
        except AssertionError as e:
            # Whether rclpy's DDS discovered the simulator's writers tells a discovery failure from a data one.
            seen = {t: [(i.node_name, str(i.qos_profile.reliability)) for i in rclpy_node.get_publishers_info_by_topic(t)]
                    for t in ("/joint_states", "/sim/ground_truth")}
            raise AssertionError(f"{e}; writers rclpy knows of: {seen}; nodes: "
                                 f"{rclpy_node.get_node_names_and_namespaces()}") from None
        # The planner hears /detections (10 Hz) once its subscription matches the simulator's publisher.
        wait_for(lambda: client.call(cmd="strategies", object_id="antenna")[0]["response"]["success"], 20,
                 "the planner to have seen the antenna")
        yield {"client": client, "observer": observer, "antenna": antenna, "planner": planner, "procs": procs,
               "node": rclpy_node, "sim": sim}
    finally:
        client.close()
        if observer is not None:
            observer.close()


def truth(client, object_id):
    line, _, _ = client.call(cmd="truth")
    assert line["event"] == "truth", line
    return np.array(line["objects"][object_id]["position"])


def test_bad_requests_are_refused_with_their_reasons(rig):
    c = rig["client"]
    line, _, _ = c.call(cmd="grab", object_id="satellite")
    assert line["status"] == "aborted" and not line["result"]["success"]
    assert "unknown object" in line["result"]["reason"] and "antenna" in line["result"]["reason"]

    line, _, _ = c.call(cmd="grab", object_id="rock")
    assert line["status"] == "aborted"
    assert "not been seen" in line["result"]["reason"], line

    line, _, _ = c.call(cmd="grab", object_id="drop_site")
    assert "not something a hand can hold" in line["result"]["reason"], line

    line, _, _ = c.call(cmd="drop", object_id="antenna")
    assert line["status"] == "aborted"
    assert "not held" in line["result"]["reason"] and "both hands are empty" in line["result"]["reason"], line

    line, _, _ = c.call(cmd="strategies", object_id="satellite")
    assert line["response"]["success"] is False and "unknown object" in line["response"]["reason"]

    # Tilt limits are -45..15 degrees in the URDF: 30 degrees down is refused, naming the limit.
    line, _, _ = c.call(cmd="head", relative=False, pan_deg=0.0, tilt_deg=30.0)
    assert line["status"] == "aborted"
    reason = line["result"]["reason"]
    assert "head_tilt" in reason and "15.0] deg" in reason, reason
    line, _, _ = c.call(cmd="head", relative=True, pan_deg=-75.0, tilt_deg=0.0)
    assert "head_pan" in line["result"]["reason"] and "-60.0" in line["result"]["reason"], line
    # Nothing moved.
    assert abs(rig["observer"].joints["head_tilt"]) < 1e-6


def test_both_arms_case_lists_two_strategies_best_first(rig):
    line, _, _ = rig["client"].call(cmd="strategies", object_id="antenna")
    r = line["response"]
    assert r["success"], r
    assert sorted(r["strategies"]) == ["left_arm", "right_arm"]
    assert len(r["scores"]) == 2 and all(s > 0 for s in r["scores"])
    assert r["scores"][0] >= r["scores"][1]


def test_head_moves_absolute_and_relative_and_stops_where_it_is_on_cancel(rig):
    c, obs = rig["client"], rig["observer"]
    line, feedback, _ = c.call(cmd="head", relative=False, pan_deg=20.0, tilt_deg=10.0)
    assert line["status"] == "succeeded", line
    # Feedback counts up to the end (its last samples may come after the result: separate topics).
    progress = [f["progress"] for f in feedback]
    assert progress and progress == sorted(progress) and 0.5 < progress[-1] <= 1.0, progress
    assert math.degrees(obs.joints["head_pan"]) == pytest.approx(20.0, abs=0.6)
    assert math.degrees(obs.joints["head_tilt"]) == pytest.approx(10.0, abs=0.6)
    assert line["result"]["pan_rad"] == pytest.approx(math.radians(20.0), abs=0.01)

    line, _, _ = c.call(cmd="head", relative=True, pan_deg=-30.0, tilt_deg=-20.0)
    assert line["status"] == "succeeded", line
    wait_for(lambda: abs(math.degrees(obs.joints["head_pan"]) + 10.0) < 0.6, 5, "head pan at -10 degrees")
    assert math.degrees(obs.joints["head_tilt"]) == pytest.approx(-10.0, abs=0.6)

    # A full sweep takes about 2 s at 1 rad/s peak; cancelled after 0.5 s it stops part-way and stays there.
    line, _, other = c.call(cmd="head", relative=False, pan_deg=-59.0, tilt_deg=-10.0, cancel_after_s=0.5)
    assert line["status"] == "canceled", line
    assert other and other[0]["accepted"]
    stopped = obs.joints["head_pan"]
    assert math.radians(-58.0) < stopped < math.radians(-10.5), math.degrees(stopped)
    # Still there a second later: the cancel held the joints, it did not just stop reporting.
    t0 = time.monotonic()
    wait_for(lambda: time.monotonic() - t0 > 1.0, 3, "a second of stillness")
    assert obs.joints["head_pan"] == pytest.approx(stopped, abs=0.005)
    assert line["result"]["pan_rad"] == pytest.approx(stopped, abs=0.005)


def test_grab_attaches_the_antenna_to_the_chosen_hand_and_drop_puts_it_where_asked(rig):
    c, obs, antenna = rig["client"], rig["observer"], rig["antenna"]
    start = truth(c, "antenna")
    line, _, _ = c.call(cmd="strategies", object_id="antenna")
    ranked = line["response"]["strategies"]
    # Ask for the second-best strategy: the node must use the one the operator chose.
    chosen = ranked[-1]
    side = chosen.split("_")[0]
    hand = f"{side[0]}_grasp"
    line, feedback, _ = c.call(cmd="grab", object_id="antenna", strategy=chosen)
    assert line["status"] == "succeeded", line
    r = line["result"]
    assert r["success"] and r["strategy"] == chosen and r["arm"] == side, r
    assert r["position_error_m"] < 1e-3 and r["orientation_error_rad"] < math.radians(1.0)
    phases = [f["phase"] for f in feedback]
    seen = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
    assert [p for p in seen if p in PHASES] == PHASES, seen
    progress = [f["progress"] for f in feedback]
    assert progress == sorted(progress) and 0.8 < progress[-1] <= 1.0, progress

    # Truth: the antenna's grasp point is in the chosen hand, and the antenna was lifted with it.
    held = truth(c, "antenna")
    grasp_point = held + np.array([0.0, 0.0, antenna["grasp_height_m"]])
    hand_now = obs.hand_world(hand)
    other_hand = obs.hand_world(("r" if side == "left" else "l") + "_grasp")
    assert np.linalg.norm(grasp_point - hand_now) < 0.04, (grasp_point, hand_now)
    assert np.linalg.norm(grasp_point - other_hand) > 0.04
    assert held[2] > start[2] + 0.02, (start, held)

    # It follows the hand: a second grab of it is refused, and a DROP moves it.
    line, _, _ = c.call(cmd="grab", object_id="antenna")
    assert "already held" in line["result"]["reason"] and side in line["result"]["reason"], line

    # Put it down 9 cm away, in front and out to the holding arm's side: with HOAP-3's one-way elbows and
    # 60-degree wrists, a grasp point 0.09 m above the pelvis can be placed only in small pockets, this one and
    # where it was picked up among them.
    sign = 1.0 if side == "left" else -1.0
    place = [0.13, 0.08 * sign, 0.0]
    line, feedback, _ = c.call(cmd="drop", object_id="antenna", place=place)
    assert line["status"] == "succeeded", line
    # The drop's own way: the holding arm and the approach direction it found for this place.
    assert line["result"]["arm"] == side and line["result"]["strategy"].startswith(f"{chosen}_inward_"), line
    assert [p for p in dict.fromkeys(f["phase"] for f in feedback)] == ["place", "open", "retreat"]
    down = truth(c, "antenna")
    assert down[2] == pytest.approx(0.0, abs=1e-9)
    miss = math.hypot(down[0] - place[0], down[1] - place[1])
    assert miss < 0.015, f"landed {miss:.4f} m from where asked: {down} vs {place}"

    line, _, _ = c.call(cmd="drop", object_id="antenna")
    assert "not held" in line["result"]["reason"], line
    # The node remembers where it put it: the antenna can be listed again, with the hand free.
    line, _, _ = c.call(cmd="strategies", object_id="antenna")
    assert line["response"]["success"], line


def test_parameters_are_real_ros_parameters(rig):
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    node = rig["node"]
    listing = node.create_client(ListParameters, "/arm_planner/list_parameters")
    wait_for(lambda: listing.wait_for_service(timeout_sec=0.1), 40, "/arm_planner/list_parameters")
    fut = listing.call_async(ListParameters.Request())
    wait_for(fut.done, 10, "the parameter list")
    names = set(fut.result().result.names)
    for n in ["grasp.clik.max_iterations", "grasp.linear_speed_m_s", "head.max_speed_rad_s", "grasp_types",
              "trajectory_lead_s", "completion_tolerance_rad", "use_sim_truth"]:
        assert n in names, n
    setter = node.create_client(SetParameters, "/arm_planner/set_parameters")
    wait_for(lambda: setter.wait_for_service(timeout_sec=0.1), 40, "/arm_planner/set_parameters")
    bad = Parameter(name="grasp.clik.position_gain_dt",
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=2.5))
    fut = setter.call_async(SetParameters.Request(parameters=[bad]))
    wait_for(fut.done, 10, "the set answer")
    res = fut.result().results[0]
    assert not res.successful and "position_gain_dt" in res.reason
    good = Parameter(name="head.max_speed_rad_s",
                     value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=2.0))
    fut = setter.call_async(SetParameters.Request(parameters=[good]))
    wait_for(fut.done, 10, "the set answer")
    assert fut.result().results[0].successful
    getter = node.create_client(GetParameters, "/arm_planner/get_parameters")
    wait_for(lambda: getter.wait_for_service(timeout_sec=0.1), 40, "/arm_planner/get_parameters")
    fut = getter.call_async(GetParameters.Request(names=["head.max_speed_rad_s"]))
    wait_for(fut.done, 10, "the get answer")
    assert fut.result().values[0].double_value == 2.0


def arm_joints(observer, side):
    prefix = side[0]
    return np.array([observer.joints[f"{prefix}_{j}"] for j in
                     ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist", "gripper")])


def test_head_moves_alongside_a_grab_and_a_second_arm_goal_waits_its_turn(rig):
    c, obs = rig["client"], rig["observer"]
    c.send(cmd="grab", object_id="antenna", background=True, tag="grab")
    # Grab feedback first, so the head goal really runs during the arm motion.
    wait_for(lambda: c.pump() or c.stash.get("grab"), 20, "grab feedback")
    line, _, _ = c.call(cmd="head", relative=False, pan_deg=25.0, tilt_deg=5.0)
    assert line["status"] == "succeeded", line
    assert math.degrees(obs.joints["head_pan"]) == pytest.approx(25.0, abs=0.6)
    line, _, _ = c.call(cmd="drop", object_id="antenna")
    assert line["status"] == "aborted" and "busy with GRAB of antenna" in line["result"]["reason"], line
    line, feedback, _ = c.wait("grab", timeout=60)
    assert line["status"] == "succeeded", line
    assert feedback, "no grab feedback"
    # The head stayed where it was sent while the arm finished.
    assert math.degrees(obs.joints["head_pan"]) == pytest.approx(25.0, abs=0.6)


def test_a_cancelled_grab_holds_the_arm_where_it_is_and_a_new_grab_then_succeeds(rig):
    c, obs = rig["client"], rig["observer"]
    start = truth(c, "antenna")
    line, _, other = c.call(cmd="grab", object_id="antenna", strategy="left_arm", cancel_after_s=1.0)
    assert line["status"] == "canceled", line
    assert other and other[0]["accepted"]
    assert "nothing was grasped" in line["result"]["reason"], line
    stopped = arm_joints(obs, "left")
    assert np.abs(stopped).max() > 0.05, "the arm never moved"
    t0 = time.monotonic()
    wait_for(lambda: time.monotonic() - t0 > 1.0, 3, "a second of stillness")
    assert np.abs(arm_joints(obs, "left") - stopped).max() < 0.005
    assert np.linalg.norm(truth(c, "antenna") - start) < 1e-9
    # From the posture it was stopped in, a new grab plans and succeeds.
    line, _, _ = c.call(cmd="grab", object_id="antenna", strategy="left_arm")
    assert line["status"] == "succeeded", line


def test_a_trajectory_the_simulator_rejects_fails_the_goal_with_its_reason(rig):
    from rcl_interfaces.srv import SetParameters
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    node = rig["node"]
    setter = node.create_client(SetParameters, "/arm_planner/set_parameters")
    wait_for(lambda: setter.wait_for_service(timeout_sec=0.1), 40, "/arm_planner/set_parameters")
    # Joint-space moves planned at 20 rad/s peak exceed the URDF's 5.8 rad/s, which the simulator enforces.
    fast = Parameter(name="grasp.max_joint_speed_rad_s",
                     value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=20.0))
    fut = setter.call_async(SetParameters.Request(parameters=[fast]))
    wait_for(fut.done, 10, "the set answer")
    assert fut.result().results[0].successful
    line, _, _ = rig["client"].call(cmd="grab", object_id="antenna")
    assert line["status"] == "aborted", line
    reason = line["result"]["reason"]
    assert "rejected" in reason and "rad/s" in reason, reason


def test_a_simulator_killed_mid_grab_fails_the_grab_at_once_naming_it(rig):
    """The planner follows the heartbeat of the process that executes its trajectories: a dead robot fails the
    motion within the heartbeat's loss time, not at the planned end plus the completion timeout."""
    import signal
    c, obs = rig["client"], rig["observer"]
    start = arm_joints(obs, "left")
    c.send(cmd="grab", object_id="antenna", strategy="left_arm")
    wait_for(lambda: np.abs(arm_joints(obs, "left") - start).max() > 0.05, 20, "the grab under way")
    os.kill(rig["sim"].pid, signal.SIGKILL)
    killed = time.monotonic()
    line, _, _ = c.wait(timeout=15)
    answered_s = time.monotonic() - killed
    assert line["status"] == "aborted", line
    assert "the robot (/joint_state_sim) stopped: no heartbeat" in line["result"]["reason"], line
    # Within the loss time (0.8 s) and some scheduling, far from the grab's planned end and timeout.
    assert answered_s < 2.0, f"answered {answered_s:.2f} s after the kill"
