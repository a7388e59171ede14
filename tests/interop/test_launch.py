"""rcp_launch with real nodes: brings them up, restarts one killed with SIGKILL, stops everything on SIGINT; gives
up on a node that keeps ending (an ERROR line and a fault notification on /rcp/faults), kills and restarts a node
that stops beating, takes its nodes with it when killed with SIGKILL, and refuses bad supervisor settings in one
line; and, once every node is up, prints one banner with the addresses the nodes really listen on.

rclpy has no rcp_msgs types, so the fault notification is read the way any ROS tool without them would: the
recorder, started by the test, records /rcp/faults, and mcap-ros2-support decodes the bag with the schema the
recorder stored; rclpy checks the launcher's publisher on the graph.
"""
import os
import re
import signal
import subprocess
from pathlib import Path

import pytest
import yaml

from conftest import BIN_DIR, REPO, binary, free_domains, free_tcp_port, spin_until, wait_for
from rcp_client import RcpClient

LUNAR = REPO / "config" / "lunar.yaml"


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


def kill_if_alive(pids):
    for pid in pids:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)


def scenario(tmp_path: Path, node_args: dict | None = None, **launch) -> Path:
    """The lunar scenario with `launch` settings changed and extra arguments per node, written to tmp_path (the
    params file is still the checkout's)."""
    s = yaml.safe_load(LUNAR.read_text())
    s["launch"]["params_file"] = str(REPO / "config" / s["launch"]["params_file"])
    s["launch"].update(launch)
    for n in s["launch"]["nodes"]:
        n["args"] = (node_args or {}).get(n["name"], [])
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(s, sort_keys=False))
    return path


def start_launcher(procs, domain: int, nodes: list[str], config: Path = LUNAR, bin_dir: Path = BIN_DIR):
    return procs.start("rcp_launch", "--config", str(config), "--only", ",".join(nodes), "--no-record", "--no-build",
                       "--bin-dir", str(bin_dir), domain=domain)


def stop(procs, launcher):
    os.kill(launcher.pid, signal.SIGINT)
    launcher.wait(timeout=20)
    assert launcher.returncode == 0, procs.log_of(launcher)


def publications(rclpy_node, node: str) -> list:
    """What `/node` publishes, as rclpy sees it; nothing while rclpy has not discovered the node."""
    from rclpy.node import NodeNameNonExistentError

    try:
        return rclpy_node.get_publisher_names_and_types_by_node(node, "/")
    except NodeNameNonExistentError:
        return []


def greeting(port: int) -> str | None:
    """The gateway's greeting on `port`, or None while nothing listens there."""
    try:
        client = RcpClient("127.0.0.1", port, timeout=5)
    except OSError:
        return None
    client.close()
    return client.greeting


def test_launcher_restarts_a_killed_node_and_stops_all_on_sigint(procs, domain_id, rclpy_node):
    launcher = start_launcher(procs, domain_id, ["joint_state_sim"])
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

    stop(procs, launcher)
    wait_for(lambda: not alive(second), 10, "the simulator gone after the launcher stopped")
    assert "stopped" in procs.log_of(launcher)


def test_launcher_starts_nodes_one_at_a_time_each_once_the_one_before_is_up(procs, domain_id):
    nodes = ["joint_state_sim", "gait_planner", "arm_planner"]
    launcher = start_launcher(procs, domain_id, nodes)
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
    stop(procs, launcher)


def test_a_kill_9_of_the_launcher_ends_every_node_and_a_new_launcher_gets_the_same_ports(procs, domain_id, tmp_path):
    port = free_tcp_port()
    config = scenario(tmp_path, node_args={"rcp_gateway": ["--listen", f"127.0.0.1:{port}"]})
    nodes = ["joint_state_sim", "gait_planner", "rcp_gateway"]
    first = start_launcher(procs, domain_id, nodes, config)
    wait_for(lambda: greeting(port), 60, f"the gateway's greeting on port {port}")
    children = {n: pids_of(procs.log_of(first), n) for n in nodes}
    assert all(len(p) == 1 for p in children.values()), children
    children = [p[0] for p in children.values()]

    os.kill(first.pid, signal.SIGKILL)
    first.wait(timeout=5)
    try:
        wait_for(lambda: not any(alive(p) for p in children), 3, "every node of the killed launcher gone")
    finally:
        kill_if_alive(children)

    second = start_launcher(procs, domain_id, nodes, config)
    assert wait_for(lambda: greeting(port), 60, f"the new gateway's greeting on port {port}").startswith("OK RCP")
    log = procs.log_of(second)
    assert all(len(pids_of(log, n)) == 1 for n in nodes), log
    assert " ERROR " not in log and "restarting" not in log, log
    stop(procs, second)


def test_once_every_node_is_up_one_banner_says_where_to_connect_and_each_address_answers(procs, tmp_path):
    robot, ground = free_domains(2)
    gw, relay, hmi = free_tcp_port(), free_tcp_port(), free_tcp_port()
    config = scenario(tmp_path, ground_domain_offset=ground - robot, node_args={
        "rcp_gateway": ["--listen", f"127.0.0.1:{gw}"],
        "delay_relay": ["--listen", f"127.0.0.1:{relay}", "--gateway", f"127.0.0.1:{gw}"],
        "rcp_hmi": ["--listen", f"127.0.0.1:{hmi}", "--rcp", f"127.0.0.1:{relay}"],
    })
    nodes = ["joint_state_sim", "rcp_gateway", "delay_relay", "rcp_hmi"]
    launcher = start_launcher(procs, robot, nodes, config)
    banner = wait_for(lambda: re.search(r"Every node is up\.\n(.*?)\n=+", procs.log_of(launcher), re.S), 90,
                      "the banner")
    text = banner.group(1)
    rcp = BIN_DIR / "rcp"
    here = os.path.relpath(rcp) if str(rcp).startswith(os.getcwd()) else str(rcp)
    direct = re.search(rf"own port:  {re.escape(here)} 127\.0\.0\.1:(\d+)$", text, re.M)
    delayed = re.search(rf"the link:    {re.escape(here)} 127\.0\.0\.1:(\d+)$", text, re.M)
    url = re.search(r"HMI: open (http://127\.0\.0\.1:(\d+)/\?token=(\S+))$", text, re.M)
    assert direct and delayed and url, text
    assert (int(direct.group(1)), int(delayed.group(1)), int(url.group(2))) == (gw, relay, hmi), text
    assert "Ctrl-C stops everything." in text and "gateway.yaml" in text, text
    # Each address is what the banner says it is: the gateway's greeting, directly and through the relay, and the
    # HMI's page for the token.
    assert greeting(gw).startswith("OK RCP"), greeting(gw)
    assert wait_for(lambda: greeting(relay), 20, "the greeting through the relay").startswith("OK RCP")
    import urllib.request
    opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor())
    with opener.open(url.group(1), timeout=10) as page:
        assert page.status == 200 and "<html" in page.read().decode().lower()
    # Once.
    assert procs.log_of(launcher).count("Every node is up.") == 1
    stop(procs, launcher)


@pytest.mark.parametrize("exit_code", [1, 0], ids=["crashes", "exits_0"])
def test_a_node_that_keeps_ending_is_given_up_with_a_fault_notification(procs, domain_id, tmp_path, request,
                                                                        exit_code):
    # The node: a script that ends with `exit_code` as soon as the test says so, every time it is started.
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    crash_now = tmp_path / "crash_now"
    fake = bin_dir / "gait_planner"
    fake.write_text(f"#!/bin/sh\nwhile [ ! -e '{crash_now}' ]; do sleep 0.02; done\nexit {exit_code}\n")
    fake.chmod(0o755)
    config = scenario(tmp_path, restart_initial_backoff_s=0.5, restart_max_backoff_s=1.0, max_restarts=3,
                      restart_window_s=60.0)
    bags = tmp_path / "bags"
    recorder = procs.start("recorder", "--output", str(bags), domain=domain_id)
    wait_for(lambda: "recorder up" in procs.log_of(recorder), 30, "the recorder up")
    launcher = start_launcher(procs, domain_id, ["gait_planner"], config, bin_dir)
    wait_for(lambda: re.search(r"subscribed topic=/rcp/faults\b", procs.log_of(recorder)), 30,
             "the recorder subscribed to /rcp/faults")
    rclpy_node = request.getfixturevalue("rclpy_node")
    spin_until(rclpy_node, lambda: ("/rcp/faults", ["rcp_msgs/msg/Notification"]) in publications(rclpy_node, "rcp_launch"),
               30, "/rcp_launch publishing /rcp/faults")
    from rclpy.qos import ReliabilityPolicy
    infos = rclpy_node.get_publishers_info_by_topic("/rcp/faults")
    assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.RELIABLE], infos

    crash_now.touch()
    given_up = wait_for(lambda: [l for l in procs.log_of(launcher).splitlines()
                                 if " ERROR " in l and "given up" in l], 60, "the launcher giving the node up")
    assert "node=gait_planner" in given_up[0] and f"code {exit_code}" in given_up[0], given_up
    log = procs.log_of(launcher)
    assert len(pids_of(log, "gait_planner")) == 4, log
    assert ("node exited unasked; restarting" if exit_code == 0 else "node died; restarting") in log, log

    os.kill(recorder.pid, signal.SIGINT)
    recorder.wait(timeout=30)
    assert recorder.returncode == 0, procs.log_of(recorder)
    from mcap_ros2.reader import read_ros2_messages
    faults = [(m.ros_msg.kind, m.ros_msg.subject, m.ros_msg.text) for f in sorted(bags.glob("*/*.mcap"))
              for m in read_ros2_messages(str(f), topics=["/rcp/faults"])]
    assert len(faults) == 1, faults
    kind, subject, text = faults[0]
    assert (kind, subject) == ("fault", "/gait_planner"), faults
    assert "after 3 restarts within 60 s" in text and "not restarted again" in text, text
    # Given up for good: nothing started it again meanwhile.
    assert len(pids_of(procs.log_of(launcher), "gait_planner")) == 4
    stop(procs, launcher)


def test_a_node_that_stops_beating_is_killed_and_restarted(procs, domain_id, tmp_path):
    config = scenario(tmp_path, liveness_timeout_s=1.0)
    launcher = start_launcher(procs, domain_id, ["joint_state_sim"], config)
    watched = lambda pid: f"heartbeat seen; liveness watched node=joint_state_sim pid={pid} " in procs.log_of(launcher)
    first = wait_for(lambda: pids_of(procs.log_of(launcher), "joint_state_sim"), 20, "the simulator started")[0]
    wait_for(lambda: watched(first), 30, "the launcher watching the simulator's beats")
    # Hung: the process is there, and says nothing more.
    os.kill(first, signal.SIGSTOP)
    try:
        second = wait_for(lambda: [p for p in pids_of(procs.log_of(launcher), "joint_state_sim") if p != first], 20,
                          "a new simulator")[0]
        assert not alive(first), "the hung simulator still there"
        log = procs.log_of(launcher)
        assert re.search(rf"no heartbeat; killing the hung node node=joint_state_sim pid={first} ", log), log
        assert re.search(r"node died; restarting node=joint_state_sim exit=SIGKILL", log), log
        wait_for(lambda: watched(second), 30, "the launcher watching the new simulator's beats")
    finally:
        kill_if_alive([first])
    stop(procs, launcher)


@pytest.mark.parametrize("setting,value", [
    ("restart_initial_backoff_s", 0),
    ("restart_initial_backoff_s", -1.5),
    ("restart_max_backoff_s", 0.1),
    ("max_restarts", 0),
    ("max_restarts", -2),
    ("restart_window_s", 0),
    ("liveness_timeout_s", -1),
    ("liveness_timeout_s", "soon"),
    ("start_wait_s", -1),
])
def test_a_bad_supervisor_setting_is_one_line_naming_it(tmp_path, setting, value):
    config = scenario(tmp_path, **{setting: value})
    env = dict(os.environ, RUST_BACKTRACE="1", RUST_LOG="info")
    r = subprocess.run([str(binary("rcp_launch")), "--config", str(config), "--no-build", "--bin-dir", str(BIN_DIR)],
                       capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode != 0
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("rcp_launch: error: "), r.stderr
    assert f"launch.{setting}" in lines[0], lines[0]
    assert "panicked" not in r.stderr and "backtrace" not in r.stderr.lower() and r.stdout == ""


def test_an_unknown_supervisor_key_is_one_line_naming_it(tmp_path):
    config = scenario(tmp_path, max_restart=3)
    r = subprocess.run([str(binary("rcp_launch")), "--config", str(config), "--no-build"], capture_output=True,
                       text=True, timeout=30, env=dict(os.environ, RUST_BACKTRACE="1"))
    assert r.returncode != 0
    assert len(r.stderr.splitlines()) == 1 and "max_restart" in r.stderr, r.stderr
