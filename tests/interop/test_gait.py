"""gait_planner against the simulator and a real rclpy node: walks, turns, cancel, refusals, GOTO and parameters.

The simulator runs four times faster than real time and the planner on its /clock. Goals go through the
`gait_goal` example binary (rclpy has no Python types for the project's actions); it prints the goal's
acceptance, feedback and result as JSON lines. Motion is judged by rclpy from the simulator's ground truth
(/sim/ground_truth), the robot's own estimate (/odom), and the measured joints with Pinocchio's FK.
"""
import json
import math
import re
import subprocess
import time

import pytest
from conftest import BIN_DIR, CONFIG, REPO, spin_until

STEP_LENGTH_M = 0.05          # gait_planner's step_length_m in config/params.yaml
ODOM_SCALE_ERROR = 0.03       # joint_state_sim's odom_scale_error default: the estimate overshoots by 3 %
APPROACH_RANGE_M = 0.15       # gait_planner's approach_range_m
COM_OFFSET_X_M = -0.022       # the body (between the feet) is this far ahead of base_link along its heading
ANTENNA_XY = (2.2, 0.10)      # config/lunar.yaml; the antenna stands still
TRUTH_TOL_M = 0.01            # the true displacement equals the plan's within this
TIME_SCALE = "4"


def example(name: str):
    path = BIN_DIR / "examples" / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: build it with `cargo build --release -p gait_planner --examples`")
    return path


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Robot:
    """The latest ground truth, odometry and joint states, as rclpy receives them."""

    def __init__(self, node):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        self.node = node
        self.truth = None
        self.odom = None
        self.joints = None
        self.joint_times = []
        node.create_subscription(PoseStamped, "/sim/ground_truth", lambda m: setattr(self, "truth", m.pose), 10)
        node.create_subscription(Odometry, "/odom", lambda m: setattr(self, "odom", m.pose.pose), 10)

        def on_joints(m):
            self.joints = m
            self.joint_times.append(time.monotonic())
        node.create_subscription(JointState, "/joint_states", on_joints, 10)

    def pose(self, which: str):
        p = getattr(self, which)
        return p.position.x, p.position.y, yaw_of(p.orientation)

    def spin(self, seconds: float):
        t0 = time.monotonic()
        spin_until(self.node, lambda: time.monotonic() - t0 >= seconds, seconds + 5, f"{seconds} s of spinning")


@pytest.fixture
def robot(procs, domain_id, rclpy_node):
    procs.start("joint_state_sim", "--time-scale", TIME_SCALE, domain=domain_id)
    gait = procs.start("gait_planner", "--use-sim-time", domain=domain_id)
    from rclpy.action import get_action_names_and_types
    r = Robot(rclpy_node)
    spin_until(rclpy_node, lambda: r.truth is not None and r.odom is not None and r.joints is not None, 30,
               "ground truth, odometry and joint states from the simulator")
    wanted = {"/gait_planner/walk", "/gait_planner/turn", "/gait_planner/goto"}
    spin_until(rclpy_node, lambda: wanted <= {n for n, _ in get_action_names_and_types(rclpy_node)}, 30,
               "the three gait actions in the ROS graph")
    assert gait.poll() is None, procs.log_of(gait)
    r.procs, r.gait, r.domain = procs, gait, domain_id
    return r


def run_goal(robot: Robot, *args: str, timeout: float = 120.0) -> list[dict]:
    """Runs gait_goal while spinning rclpy; returns its JSON events."""
    p = subprocess.Popen([str(example("gait_goal")), "--domain", str(robot.domain), "--timeout-s", str(timeout), *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    spin_until(robot.node, lambda: p.poll() is not None, timeout + 30, f"gait_goal {' '.join(args)} to finish")
    out, err = p.communicate()
    assert p.returncode == 0, f"gait_goal failed ({p.returncode}): {err}\n{robot.procs.log_of(robot.gait)}"
    events = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert events and events[0]["event"] == "goal", out
    # Let the latest ground truth and odometry (50 Hz sim time) reflect the robot at rest.
    robot.spin(0.3)
    return events


def body_of(x: float, y: float, yaw: float) -> tuple[float, float]:
    """The body centre (between the feet, where the planner puts the CoM) of a base_link pose."""
    return x + COM_OFFSET_X_M * math.cos(yaw), y + COM_OFFSET_X_M * math.sin(yaw)


def result_of(events: list[dict]) -> dict:
    results = [e for e in events if e["event"] == "result"]
    assert len(results) == 1, events
    return results[0]


def feedbacks(events: list[dict]) -> list[dict]:
    return [e["feedback"] for e in events if e["event"] == "feedback"]


def test_walk_forward_and_back_moves_truth_by_the_plan_and_odometry_within_its_drift(robot):
    x0, y0, yaw0 = robot.pose("truth")
    ox0, oy0, _ = robot.pose("odom")
    events = run_goal(robot, "walk", "--steps", "4")
    res = result_of(events)
    assert res["status"] == "succeeded" and res["result"]["success"], res
    fb = feedbacks(events)
    assert fb and fb[-1]["steps_done"] == 4 and all(f["steps_total"] == 4 for f in fb), fb
    assert [f["steps_done"] for f in fb] == sorted(f["steps_done"] for f in fb), "steps_done went backwards"

    x1, y1, yaw1 = robot.pose("truth")
    assert abs((x1 - x0) - 4 * STEP_LENGTH_M) < TRUTH_TOL_M, f"true advance {x1 - x0:.4f} m"
    assert abs(y1 - y0) < TRUTH_TOL_M and abs(wrap(yaw1 - yaw0)) < 0.02, (y1 - y0, yaw1 - yaw0)
    ox1, oy1, oyaw1 = robot.pose("odom")
    expected_odom = 4 * STEP_LENGTH_M * (1 + ODOM_SCALE_ERROR)
    assert abs((ox1 - ox0) - expected_odom) < TRUTH_TOL_M, f"odometry advance {ox1 - ox0:.4f} m"
    # The result reports the final estimate.
    r = res["result"]
    assert abs(r["x_m"] - ox1) < 2e-3 and abs(r["y_m"] - oy1) < 2e-3 and abs(wrap(r["yaw_rad"] - oyaw1)) < 2e-3, r

    events = run_goal(robot, "walk", "--steps", "-2")
    assert result_of(events)["result"]["success"], events
    x2, _, _ = robot.pose("truth")
    assert abs((x2 - x1) + 2 * STEP_LENGTH_M) < TRUTH_TOL_M, f"true retreat {x2 - x1:.4f} m"


def test_a_turn_of_90_degrees_turns_the_true_heading_by_90_degrees(robot):
    x0, y0, yaw0 = robot.pose("truth")
    res = result_of(run_goal(robot, "turn", "--angle-deg", "90"))
    assert res["result"]["success"], res
    x1, y1, yaw1 = robot.pose("truth")
    assert abs(math.degrees(wrap(yaw1 - yaw0)) - 90.0) < 2.0, f"turned {math.degrees(wrap(yaw1 - yaw0)):.2f} deg"
    # The robot turns about its body (between the feet), 22 mm behind base_link.
    b0, b1 = body_of(x0, y0, yaw0), body_of(x1, y1, yaw1)
    assert math.hypot(b1[0] - b0[0], b1[1] - b0[1]) < TRUTH_TOL_M, "a turn in place moved the robot"
    res = result_of(run_goal(robot, "turn", "--angle-deg", "-45"))
    assert res["result"]["success"], res
    _, _, yaw2 = robot.pose("truth")
    assert abs(math.degrees(wrap(yaw2 - yaw1)) + 45.0) < 2.0


def sole_heights(robot: Robot):
    """World height and tilt of both soles: Pinocchio's FK of the measured joints on the true base pose."""
    import pinocchio as pin
    import numpy as np
    model = pin.buildModelFromUrdf(str(CONFIG / "hoap3.urdf"))
    data = model.createData()
    q = pin.neutral(model)
    for name, pos in zip(robot.joints.name, robot.joints.position):
        if model.existJointName(name):
            q[model.joints[model.getJointId(name)].idx_q] = pos
    pin.framesForwardKinematics(model, data, q)
    t = robot.truth
    base = pin.SE3(pin.Quaternion(t.orientation.w, t.orientation.x, t.orientation.y, t.orientation.z).matrix(),
                   np.array([t.position.x, t.position.y, t.position.z]))
    out = {}
    for frame in ("l_sole", "r_sole"):
        world = base * data.oMf[model.getFrameId(frame)]
        out[frame] = (world.translation[2], math.acos(max(-1.0, min(1.0, world.rotation[2, 2]))))
    return out


def test_cancel_mid_walk_stops_in_double_support_before_the_last_step(robot):
    x0, _, _ = robot.pose("truth")
    events = run_goal(robot, "--cancel-after-steps", "3", "walk", "--steps", "12")
    cancels = [e for e in events if e["event"] == "cancel"]
    assert cancels and cancels[0]["goals_canceling"] == 1, events
    res = result_of(events)
    assert res["status"] == "canceled" and not res["result"]["success"], res
    reason = res["result"]["reason"]
    m = re.search(r"double support after (\d+) of 12 steps", reason)
    assert m, reason
    done = int(m.group(1))
    assert 3 <= feedbacks(events)[-1]["steps_done"] <= done < 12, (done, feedbacks(events)[-1])
    # Both soles flat on the floor (the simulator pins the support sole at z = 0).
    for frame, (z, tilt) in sole_heights(robot).items():
        assert abs(z) < 2e-3 and tilt < 0.01, f"{frame} at z={z:.4f} m, tilted {tilt:.4f} rad"
    # At rest: the joints no longer move.
    before = list(robot.joints.position)
    robot.spin(0.5)
    assert max(abs(a - b) for a, b in zip(before, robot.joints.position)) < 1e-6
    # The robot went as far as the steps it reports.
    x1, _, _ = robot.pose("truth")
    assert abs((x1 - x0) - done * STEP_LENGTH_M) < TRUTH_TOL_M, (done, x1 - x0)


def test_bad_goals_are_refused_with_their_reason_and_nothing_moves(robot):
    x0, y0, yaw0 = robot.pose("truth")
    cases = [
        (("walk", "--steps", "0"), "at least one step"),
        (("walk", "--steps", "41"), "at most 40"),
        (("walk", "--steps", "-20"), "corridor"),
        (("goto", "--x", "1.0", "--y", "2.0"), "outside the corridor"),
        (("goto", "--object", "rover"), "unknown object"),
        (("turn", "--angle-deg", "0"), "non-zero angle"),
    ]
    for args, reason in cases:
        res = result_of(run_goal(robot, *args))
        assert res["status"] == "aborted" and not res["result"]["success"], (args, res)
        assert reason in res["result"]["reason"], (args, res)
    x1, y1, yaw1 = robot.pose("truth")
    assert math.hypot(x1 - x0, y1 - y0) < 1e-4 and abs(wrap(yaw1 - yaw0)) < 1e-4


def test_goto_the_antenna_ends_within_the_approach_range_facing_it(robot):
    events = run_goal(robot, "goto", "--object", "antenna", timeout=240.0)
    res = result_of(events)
    assert res["status"] == "succeeded" and res["result"]["success"], res
    assert "antenna" in res["result"]["reason"], res
    fb = feedbacks(events)
    assert fb and fb[-1]["distance_remaining_m"] < 0.05, fb[-1:]
    bx, by = body_of(*robot.pose("truth"))
    _, _, yaw = robot.pose("truth")
    d = math.hypot(ANTENNA_XY[0] - bx, ANTENNA_XY[1] - by)
    bearing = wrap(math.atan2(ANTENNA_XY[1] - by, ANTENNA_XY[0] - bx) - yaw)
    assert d <= APPROACH_RANGE_M, f"body {d:.3f} m from the antenna"
    assert d > 0.05, f"body {d:.3f} m from the antenna: walked into it"
    assert abs(bearing) < math.radians(5.0), f"antenna {math.degrees(bearing):.1f} deg off the heading"


def test_parameters_are_ros_parameters_and_the_next_goal_uses_them(robot):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    node = robot.node
    get = node.create_client(GetParameters, "/gait_planner/get_parameters")
    setp = node.create_client(SetParameters, "/gait_planner/set_parameters")
    assert get.wait_for_service(timeout_sec=20) and setp.wait_for_service(timeout_sec=20)

    def call(client, req, what):
        fut = client.call_async(req)
        spin_until(node, fut.done, 20, what)
        return fut.result()

    r = call(get, GetParameters.Request(names=["step_length_m", "approach_range_m", "max_steps"]), "get_parameters")
    assert r.values[0].double_value == STEP_LENGTH_M and r.values[1].double_value == APPROACH_RANGE_M
    assert r.values[2].type == ParameterType.PARAMETER_INTEGER and r.values[2].integer_value == 40

    def set_double(name, value):
        p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
        return call(setp, SetParameters.Request(parameters=[p]), "set_parameters").results[0]

    bad = set_double("step_length_m", 0.5)
    assert not bad.successful and "step_length_m" in bad.reason, bad.reason
    ok = set_double("step_length_m", 0.03)
    assert ok.successful, ok.reason
    x0, _, _ = robot.pose("truth")
    assert result_of(run_goal(robot, "walk", "--steps", "2"))["result"]["success"]
    x1, _, _ = robot.pose("truth")
    assert abs((x1 - x0) - 2 * 0.03) < TRUTH_TOL_M, f"advance {x1 - x0:.4f} m with 0.03 m steps"

    # Streaming in chunks (each sent in double support while the previous runs) walks the same plan.
    ok = set_double("trajectory_chunk_s", 1.5)
    assert ok.successful, ok.reason
    res = result_of(run_goal(robot, "walk", "--steps", "8"))
    assert res["result"]["success"], res
    x2, _, _ = robot.pose("truth")
    assert abs((x2 - x1) - 8 * 0.03) < TRUTH_TOL_M, f"advance {x2 - x1:.4f} m in chunks"
    gait_log = robot.procs.log_of(robot.gait)
    assert "PREEMPTED" not in gait_log and "rejected" not in gait_log, gait_log[-2000:]


def test_a_long_walk_goes_out_whole_and_lands_every_step(robot):
    x0, _, _ = robot.pose("truth")
    events = run_goal(robot, "walk", "--steps", "30", timeout=180.0)
    res = result_of(events)
    assert res["result"]["success"], res
    assert feedbacks(events)[-1]["steps_done"] == 30
    x1, _, _ = robot.pose("truth")
    assert abs((x1 - x0) - 30 * STEP_LENGTH_M) < TRUTH_TOL_M, f"advance {x1 - x0:.4f} m"


def test_goto_a_point_walks_the_planned_route(robot):
    # From a fresh start (estimate = truth) the route is planned on the estimate and executed by the joints:
    # the true body ends on the point, and the estimate, which drifts as it walks, reports where it believes.
    res = result_of(run_goal(robot, "goto", "--x", "0.5", "--y", "0.3"))
    assert res["result"]["success"] and res["result"]["reason"] == "reached point (0.500, 0.300)", res
    tx, ty = body_of(*robot.pose("truth"))
    assert math.hypot(tx - 0.5, ty - 0.3) < TRUTH_TOL_M, (tx, ty)
    # Drift over the 0.58 m walked: 3 % of the distance, 0.02 rad of heading per metre.
    ox, oy = body_of(*robot.pose("odom"))
    assert math.hypot(ox - 0.5, oy - 0.3) < 0.04, (ox, oy)
    assert abs(res["result"]["distance_to_target_m"] - math.hypot(ox - 0.5, oy - 0.3)) < 2e-3, res
