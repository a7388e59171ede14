"""Faults the operator must be able to trust, against the real processes: STOP stops whatever the robot executes
(a goal someone else sent, a walk a killed gateway left), a planner or the simulator killed mid-walk is answered
within a second or two and the next motion works, and a failed queued motion aborts the queue behind it.

The robot's true pose comes from the simulator's /sim/ground_truth through an rclpy subscriber (Fast DDS)."""
import json
import os
import signal
import socket
import subprocess
import threading
import time

import pytest
from conftest import BIN_DIR, RclpyPeer, free_tcp_port, wait_for, wait_listening
from rcp_client import RcpClient

SECRET = "fault-test"
ROBOT_TIMEOUT_S = 5.0


def example(name: str):
    return BIN_DIR / "examples" / name


class Truth:
    """/sim/ground_truth as rclpy sees it, with the arrival time of every sample."""

    def __init__(self, domain: int):
        from geometry_msgs.msg import PoseStamped
        self.peer = RclpyPeer(domain, f"fault_truth_{os.getpid()}")
        self.samples: list[tuple[float, float, float]] = []
        self.peer.node.create_subscription(PoseStamped, "/sim/ground_truth", self._on, 10)

    def _on(self, msg):
        with self.peer.lock:
            self.samples.append((time.monotonic(), msg.pose.position.x, msg.pose.position.y))

    def latest(self):
        with self.peer.lock:
            return self.samples[-1] if self.samples else None

    def between(self, t0: float, t1: float):
        with self.peer.lock:
            return [(x, y) for t, x, y in self.samples if t0 <= t <= t1]

    def close(self):
        self.peer.close()


class Stack:
    """The simulator, the gait planner and the gateway on a free port, each started by the test (so it can kill
    and restart them)."""

    def __init__(self, procs, domain, tmp_path, gateway_yaml: str = ""):
        self.procs, self.domain = procs, domain
        self.config = tmp_path / "gateway.yaml"
        self.config.write_text(f"robot_timeout_s: {ROBOT_TIMEOUT_S}\ncancel_timeout_s: 5.0\n{gateway_yaml}")
        self.port = free_tcp_port()
        self.sim = procs.start("joint_state_sim", domain=domain)
        self.gait = procs.start("gait_planner", domain=domain)
        self.gateway = self.start_gateway()
        self.clients: list[RcpClient] = []

    def start_gateway(self):
        proc = self.procs.start("rcp_gateway", "--listen", f"127.0.0.1:{self.port}", "--gateway-config",
                                str(self.config), domain=self.domain, env={"RCP_GATEWAY_SECRET_OPERATOR": SECRET})
        wait_listening(self.procs, proc, self.port, 20, f"rcp_gateway accepting on port {self.port}")
        return proc

    def operator(self) -> RcpClient:
        c = RcpClient("127.0.0.1", self.port)
        self.clients.append(c)
        assert c.call(f"CONNECT operator {SECRET}", 10).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert c.call("CONTROL BEGIN", 10).endswith("COMPLETED")
        assert "FAULT" in c.call("SUBSCRIBE FAULT", 10)
        return c

    def close(self):
        for c in self.clients:
            c.close()


def first_walk(c: RcpClient, line: str = "MOVE TURNING LEFT 5 DEGREES", within: float = 60.0) -> str:
    """A motion that completes: the planner refuses goals until its first joint states have arrived."""
    deadline = time.monotonic() + within
    while True:
        cid, last = c.motion(line, 60)
        if " COMPLETED" in last:
            return last
        assert time.monotonic() < deadline, f"no motion completed: {last}"
        time.sleep(0.5)


def moving(truth: Truth, x0: float, by: float = 0.02) -> bool:
    latest = truth.latest()
    return latest is not None and abs(latest[1] - x0) > by


def still_over(truth: Truth, seconds: float) -> float:
    """Observes the truth for `seconds` (an observation window, not a wait for a condition); how far it moved."""
    t0 = time.monotonic()
    wait_for(lambda: time.monotonic() - t0 >= seconds and truth.latest() and truth.latest()[0] >= t0 + seconds,
             seconds + 10, f"{seconds} s of ground truth")
    pts = truth.between(t0, t0 + seconds)
    assert len(pts) > 10, pts
    return max(abs(x - pts[0][0]) + abs(y - pts[0][1]) for x, y in pts)


@pytest.fixture
def stack(procs, domain_id, tmp_path):
    s = Stack(procs, domain_id, tmp_path)
    yield s
    s.close()


@pytest.fixture
def truth(domain_id):
    t = Truth(domain_id)
    yield t
    t.close()


def test_stop_stops_a_walk_the_gateway_never_started_and_completes_once_the_robot_is_still(stack, truth):
    c = stack.operator()
    first_walk(c)
    wait_for(truth.latest, 20, "ground truth")
    x0 = truth.latest()[1]
    # A walk sent straight to the planner's action, not through RCP (another tool, a predecessor gateway).
    walker = subprocess.Popen([str(example("gait_goal")), "--domain", str(stack.domain), "walk", "--steps", "30"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: moving(truth, x0), 30, "the robot walking")
        t = c.send("DIRECT STOP")
        last = c.wait_reply(t, lambda l: True, 15, "the STOP's answer")
        assert last == f"OK COMMAND {t['id']} COMPLETED", last
        moved = still_over(truth, 2.0)
        assert moved < 0.02, f"the robot moved {moved:.3f} m in the 2 s after STOP completed"
        out, _ = walker.communicate(timeout=30)
        results = [json.loads(l) for l in out.splitlines() if '"result"' in l]
        assert results and results[-1]["status"] == "canceled", out
    finally:
        if walker.poll() is None:
            walker.kill()
            walker.wait()
    # And the robot takes the next motion: the stop was the planner's continuation to double support, not the
    # last-resort hold of a refused one (which leaves the feet where a new plan cannot start).
    first_walk(c, within=20)
    assert "holding the measured posture" not in stack.procs.log_of(stack.gait)


def test_after_a_gateway_is_killed_mid_walk_its_successor_stops_the_walk_it_left(stack, truth):
    c = stack.operator()
    first_walk(c)
    wait_for(truth.latest, 20, "ground truth")
    x0 = truth.latest()[1]
    c.send("MOVE WALKING FORWARD 30 STEPS")
    wait_for(lambda: moving(truth, x0), 30, "the robot walking")
    os.kill(stack.gateway.pid, signal.SIGKILL)
    stack.gateway.wait(timeout=10)
    c.close()
    stack.gateway = stack.start_gateway()
    c = stack.operator()
    t = c.send("DIRECT STOP")
    assert c.wait_reply(t, lambda l: True, 15, "the STOP's answer") == f"OK COMMAND {t['id']} COMPLETED"
    moved = still_over(truth, 2.0)
    assert moved < 0.02, f"the robot moved {moved:.3f} m in the 2 s after STOP completed"
    # The walk of 30 steps (3 m) was ended, not run out.
    assert truth.latest()[1] - x0 < 1.5, truth.latest()
    last = first_walk(c, within=20)
    # The stop was the planner's continuation to double support, not the last-resort hold of a refused one.
    assert "holding the measured posture" not in stack.procs.log_of(stack.gait)
    assert " COMPLETED" in last


def test_a_planner_killed_mid_walk_is_answered_within_two_seconds_and_its_successor_walks(stack, truth):
    c = stack.operator()
    first_walk(c)
    wait_for(truth.latest, 20, "ground truth")
    x0 = truth.latest()[1]
    t = c.send("MOVE WALKING FORWARD 30 STEPS")
    queued = c.send("MOVE TURNING LEFT 5 DEGREES")
    wait_for(lambda: moving(truth, x0), 30, "the robot walking")
    killed = time.monotonic()
    os.kill(stack.gait.pid, signal.SIGKILL)
    last = c.wait_reply(t, lambda l: l.startswith("KO"), 5, "the walk's KO")
    answered = time.monotonic() - killed
    assert last.startswith(f"KO COMMAND {t['id']} UNAVAILABLE /gait_planner stopped: no heartbeat"), last
    assert answered < 2.0, f"answered {answered:.2f} s after the kill"
    fault = c.wait_line(lambda l: l.startswith("NOTIFY FAULT /gait_planner stopped"), 2, "the fault notification")
    assert fault
    # The turn queued behind the walk does not run after it failed.
    aborted = c.wait_reply(queued, lambda l: l.startswith("KO") or " COMPLETED" in l, 5, "the queued turn's end")
    assert aborted == f"KO COMMAND {queued['id']} ABORTED after {t['id']} failed", aborted
    # Nobody streams the walk any more: the robot itself ends it (the simulator's dead-man on the planner's
    # heartbeat) at the end of the step under way, instead of playing the rest of its 30 steps unattended.
    wait_for(lambda: "trajectory orphaned: halting" in stack.procs.log_of(stack.sim), 5, "the simulator halting")
    halted_at = time.monotonic() - killed
    assert halted_at < 2.0, f"halted {halted_at:.2f} s after the kill"
    assert "stable=true" in stack.procs.log_of(stack.sim), stack.procs.log_of(stack.sim)[-2000:]
    wait_for(lambda: time.monotonic() - killed > 2.5, 5, "a step's time after the halt")
    moved = still_over(truth, 2.0)
    assert moved < 0.02, f"the robot moved {moved:.3f} m from 2.5 s to 4.5 s after the planner was killed"
    assert truth.latest()[1] - x0 < 1.5, truth.latest()
    # A STOP now: the cancel still goes to the dead planner, but its silence does not hold the answer up for the
    # second a live server gets (it completes once the joint states say the robot is still).
    sent = time.monotonic()
    stop = c.send("STOP")
    last = c.wait_reply(stop, lambda l: True, 10, "the STOP's answer")
    assert last == f"OK COMMAND {stop['id']} COMPLETED", last
    assert time.monotonic() - sent < 0.9, f"STOP answered {time.monotonic() - sent:.2f} s after it was sent"
    stack.gait.wait(timeout=10)
    stack.gait = stack.procs.start("gait_planner", domain=stack.domain)
    c.wait_line(lambda l: l.startswith("NOTIFY FAULT /gait_planner is back"), 20, "the planner back")
    last = first_walk(c, within=20)
    assert " COMPLETED" in last
    # The halt left both soles on the floor: the successor plans from there.
    assert "different heights" not in stack.procs.log_of(stack.gait) and "tilted" not in stack.procs.log_of(stack.gait)


def test_the_simulator_killed_mid_walk_fails_the_walk_naming_it(stack, truth):
    c = stack.operator()
    first_walk(c)
    wait_for(truth.latest, 20, "ground truth")
    x0 = truth.latest()[1]
    t = c.send("MOVE WALKING FORWARD 30 STEPS")
    wait_for(lambda: moving(truth, x0), 30, "the robot walking")
    killed = time.monotonic()
    os.kill(stack.sim.pid, signal.SIGKILL)
    last = c.wait_reply(t, lambda l: l.startswith("KO"), 5, "the walk's KO")
    assert time.monotonic() - killed < 2.0, f"answered {time.monotonic() - killed:.2f} s after the kill"
    assert last.startswith(f"KO COMMAND {t['id']} UNAVAILABLE /joint_state_sim stopped: no heartbeat"), last
    c.wait_line(lambda l: l.startswith("NOTIFY FAULT /joint_state_sim stopped"), 2, "the fault notification")
    # The planner learns it too, from the heartbeats, and frees its slot at once: it does not stream a stop to
    # the dead robot and wait for it to settle.
    gone = "the robot (/joint_state_sim) stopped: no heartbeat"
    wait_for(lambda: gone in stack.procs.log_of(stack.gait), 2, "the planner giving the walk up")
    assert "did not settle" not in stack.procs.log_of(stack.gait), stack.procs.log_of(stack.gait)[-2000:]
    # With no joint states a STOP cannot be confirmed: it says so instead of claiming the robot stopped.
    stop = c.send("STOP")
    last = c.wait_reply(stop, lambda l: True, 15, "the STOP's answer")
    assert last.startswith(f"KO COMMAND {stop['id']} UNAVAILABLE cannot confirm the robot is still"), last
    stack.sim.wait(timeout=10)
    stack.sim = stack.procs.start("joint_state_sim", domain=stack.domain)
    last = first_walk(c, within=30)
    assert " COMPLETED" in last


@pytest.mark.parametrize("policy", ["halt", "continue"])
def test_a_failed_queued_motion_aborts_the_rest_unless_the_gateway_continues(procs, domain_id, tmp_path, policy):
    s = Stack(procs, domain_id, tmp_path, gateway_yaml=f"on_failure: {policy}\n")
    try:
        c = s.operator()
        first_walk(c)
        bad = c.send("GOTO OBJECT(no_such_thing)")
        turn = c.send("MOVE TURNING LEFT 5 DEGREES")
        head = c.send("MOVE TURNING RIGHT 5 DEGREES")
        last = c.wait_reply(bad, lambda l: l.startswith("KO"), 30, "the GOTO refused")
        assert "no_such_thing" in last, last
        for t in (turn, head):
            end = c.wait_reply(t, lambda l: l.startswith("KO") or " COMPLETED" in l, 60, "the queued motion's end")
            if policy == "halt":
                assert end == f"KO COMMAND {t['id']} ABORTED after {bad['id']} failed", end
            else:
                assert " COMPLETED" in end, end
    finally:
        s.close()
