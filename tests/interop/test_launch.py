"""rcp_launch with real nodes: brings them up, restarts one killed with SIGKILL, stops everything on SIGINT."""
import os
import re
import signal
import time

from conftest import BIN_DIR, REPO, spin_until, wait_for


def pids_of(log: str, node: str) -> list[int]:
    return [int(m) for m in re.findall(rf"started node={node} pid=(\d+)", log)]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for our purposes.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_launcher_restarts_a_killed_node_and_stops_all_on_sigint(procs, domain_id, rclpy_node):
    launcher = procs.start("rcp_launch", "--config", str(REPO / "config" / "lunar.yaml"), "--only", "joint_state_sim",
                           "--no-record", "--no-build", "--bin-dir", str(BIN_DIR), domain=domain_id)
    first = wait_for(lambda: pids_of(procs.log_of(launcher), "joint_state_sim"), 20, "the simulator started")[0]
    spin_until(rclpy_node, lambda: ("joint_state_sim", "/") in rclpy_node.get_node_names_and_namespaces(), 20,
               "/joint_state_sim in the graph")
    # Log lines of the node come through with its prefix.
    wait_for(lambda: "[joint_state_sim]" in procs.log_of(launcher), 20, "prefixed node output")

    os.kill(first, signal.SIGKILL)
    second = wait_for(lambda: [p for p in pids_of(procs.log_of(launcher), "joint_state_sim") if p != first], 30,
                      "the simulator restarted")[0]
    assert "node died; restarting" in procs.log_of(launcher)
    assert alive(second)

    os.kill(launcher.pid, signal.SIGINT)
    launcher.wait(timeout=20)
    assert launcher.returncode == 0, procs.log_of(launcher)
    wait_for(lambda: not alive(second), 10, "the simulator gone after the launcher stopped")
    assert "stopped" in procs.log_of(launcher)


def test_launcher_starts_nodes_one_at_a_time_each_once_the_one_before_is_up(procs, domain_id):
    nodes = ["joint_state_sim", "gait_planner", "arm_planner"]
    launcher = procs.start("rcp_launch", "--config", str(REPO / "config" / "lunar.yaml"), "--only", ",".join(nodes),
                           "--no-record", "--no-build", "--bin-dir", str(BIN_DIR), domain=domain_id)
    last_up = lambda: any(l.startswith(f"[{nodes[-1]:<15}]") and "node up" in l
                          for l in procs.log_of(launcher).splitlines())
    wait_for(last_up, 60, "the last node up")
    lines = procs.log_of(launcher).splitlines()

    def first(pred) -> int:
        return next(i for i, l in enumerate(lines) if pred(l))

    started = [first(lambda l, n=n: f"started node={n} " in l) for n in nodes]
    up = [first(lambda l, n=n: l.startswith(f"[{n:<15}]") and "node up" in l) for n in nodes]
    # In the configured order, each started after the one before said it is up.
    assert started == sorted(started), lines
    for before, after in zip(up, started[1:]):
        assert before < after, "\n".join(lines)
    os.kill(launcher.pid, signal.SIGINT)
    launcher.wait(timeout=20)
    assert launcher.returncode == 0, procs.log_of(launcher)
