"""Two hosts on one machine, as a real deployment runs on two: the robot's nodes (simulator, both planners,
gateway, under rcp_launch) in one network namespace, the ground side (the delay relay's ground end, an rclpy
operator tool, the operator's RCP connection) in another, joined by a veth pair and nothing else. DDS discovery
crosses the link by multicast, as between two machines on one network; the operator grasps and puts down the
antenna and walks through the relay's delayed port; the rclpy tool sees the robot's telemetry in the ground
domain. The test creates both namespaces and removes them again.

Needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN) for `ip netns`; without it the test is skipped and says why.
"""
import ctypes
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from conftest import BIN_DIR, CONFIG, free_domain, wait_for
from rcp_client import RcpClient
from test_arm_node import write_scenario as write_arm_scenario
from test_mission import assert_motion_sequence, grab_through_the_dialogue

ROBOT_IP = "10.77.0.1"
GROUND_IP = "10.77.0.2"
DELAY_S = 1.0                  # each way
# The gateway listens beyond loopback here, which it refuses with the shipped secret: the operator's own one.
SECRET = "two-hosts-secret"
CLONE_NEWNET = 0x40000000
HERE = Path(__file__).parent


def ip(*args: str):
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def namespaces() -> str:
    return subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout


@pytest.fixture
def two_hosts(procs):
    tag = str(os.getpid() % 100000)
    robot, ground = f"rcp-robot-{tag}", f"rcp-ground-{tag}"
    veth_robot, veth_ground = f"rcpr{tag}", f"rcpg{tag}"
    try:
        ip("netns", "add", robot)
    except (subprocess.CalledProcessError, FileNotFoundError) as e:
        pytest.skip(f"no network namespaces here (`ip netns add` needs root): {getattr(e, 'stderr', e)}")
    try:
        ip("netns", "add", ground)
        ip("link", "add", veth_robot, "type", "veth", "peer", "name", veth_ground)
        ip("link", "set", veth_robot, "netns", robot)
        ip("link", "set", veth_ground, "netns", ground)
        for ns, dev, addr in ((robot, veth_robot, ROBOT_IP), (ground, veth_ground, GROUND_IP)):
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
            # SPDP discovery is multicast: route it over the link, as a LAN between two machines would.
            ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
        yield {"robot": robot, "ground": ground}
    finally:
        # The processes first (a namespace lives on while a process is in it), then the namespaces, which
        # take the veth pair with them.
        procs.stop_all()
        for ns in (robot, ground):
            subprocess.run(["ip", "netns", "delete", ns], capture_output=True)
        subprocess.run(["ip", "link", "delete", veth_robot], capture_output=True)
    # Asserted after the test body ran: nothing of the setup is left on the machine.
    left = [ns for ns in (robot, ground) if ns in namespaces()]
    assert not left, f"namespaces left behind: {left}"


def connect_in(netns: str, host: str, port: int, timeout: float) -> socket.socket:
    """A TCP connection made from inside `netns`: a short-lived thread enters the namespace (setns moves only
    the calling thread) and connects; the socket stays in that namespace after the thread ends."""
    libc = ctypes.CDLL(None, use_errno=True)
    out: dict = {}

    def run():
        fd = os.open(f"/run/netns/{netns}", os.O_RDONLY)
        try:
            if libc.setns(fd, CLONE_NEWNET) != 0:
                raise OSError(ctypes.get_errno(), f"setns into {netns}")
            deadline = time.monotonic() + timeout
            while True:
                try:
                    out["sock"] = socket.create_connection((host, port), timeout=5)
                    return
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
        except BaseException as e:  # handed to the caller's thread
            out["error"] = e
        finally:
            os.close(fd)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    if "error" in out:
        raise out["error"]
    return out["sock"]


def write_configs(tmp: Path, gw_port: int) -> tuple[Path, Path]:
    """The scenario with the antenna in reach (test_arm_node's placement), the gateway on the robot host's
    address, and the relay's config with a 1 s link and its spill directory under tmp."""
    cfg = tmp / "config"
    cfg.mkdir()
    for f in CONFIG.iterdir():
        if f.is_file() and f.name not in ("lunar.yaml", "delay_relay.yaml"):
            (cfg / f.name).symlink_to(f)
    scenario = yaml.safe_load((CONFIG / "lunar.yaml").read_text())
    reach = yaml.safe_load(write_arm_scenario(tmp)[0].read_text())
    scenario["world"]["objects"] = [o for o in reach["world"]["objects"] if o["id"] != "rock"]
    for node in scenario["launch"]["nodes"]:
        if node["name"] == "rcp_gateway":
            node["args"] = ["--listen", f"{ROBOT_IP}:{gw_port}"]
    path = cfg / "lunar.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    relay = yaml.safe_load((CONFIG / "delay_relay.yaml").read_text())
    relay["uplink"]["delay_s"] = DELAY_S
    relay["downlink"]["delay_s"] = DELAY_S
    relay["store"]["spill"]["dir"] = str(tmp / "spill")
    relay_path = cfg / "delay_relay.yaml"
    relay_path.write_text(yaml.safe_dump(relay, sort_keys=False))
    return path, relay_path


def test_robot_and_ground_on_two_hosts_joined_by_a_veth_pair(two_hosts, procs, domain_id, tmp_path):
    robot_domain, ground_domain = domain_id, free_domain()
    gw_port, relay_port = 4747, 4748      # each host has its own ports: the shipped defaults
    scenario, relay_cfg = write_configs(tmp_path, gw_port)

    launcher = procs.start("rcp_launch", "--config", str(scenario), "--only",
                           "joint_state_sim,gait_planner,arm_planner,rcp_gateway", "--no-record", "--no-build",
                           "--bin-dir", str(BIN_DIR), domain=robot_domain, netns=two_hosts["robot"],
                           env={"RCP_GATEWAY_SECRET_OPERATOR": SECRET})
    wait_for(lambda: "RCP gateway listening" in procs.log_of(launcher) or launcher.poll() is not None, 90,
             "the gateway listening on the robot host")
    assert launcher.poll() is None, procs.log_of(launcher)
    relay = procs.start("delay_relay", "--config", str(scenario), "--relay-config", str(relay_cfg),
                        "--ground-domain", str(ground_domain), "--listen", f"127.0.0.1:{relay_port}",
                        "--gateway", f"{ROBOT_IP}:{gw_port}", domain=robot_domain, netns=two_hosts["ground"])
    wait_for(lambda: "node up" in procs.log_of(relay) or relay.poll() is not None, 30, "the relay up")
    assert relay.poll() is None, procs.log_of(relay)

    # The rclpy operator tool on the ground host listens to the ground domain while the operator works.
    tool = subprocess.Popen(["ip", "netns", "exec", two_hosts["ground"], sys.executable, str(HERE / "ground_tool.py"),
                             str(ground_domain), "25"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, ROS_DOMAIN_ID=str(ground_domain)))
    op = RcpClient("", 0, sock=connect_in(two_hosts["ground"], "127.0.0.1", relay_port, 30))
    try:
        rtt = 2 * DELAY_S
        assert op.call(f"CONNECT operator {SECRET}", 3 * rtt + 5).split(" TOKEN ")[0].endswith("PROFILE operator CONTROL")
        assert op.call("CONTROL BEGIN", 3 * rtt).endswith("COMPLETED")
        # The robot side answers from its DDS graph: the position from the simulator's /odom.
        answer = wait_for(lambda: (lambda a: a if " COMPLETED POSITION " in a else None)(
            op.call("QUERY POSITION", 3 * rtt)), 60, "a position from the robot host")
        x, y, _ = (float(v) for v in answer.split("POSITION ", 1)[1].split())
        assert abs(x) < 0.1 and abs(y) < 0.1, answer
        grab_through_the_dialogue(op, "left_arm")
        drop_id, last = op.motion("DROP OBJECT(antenna)", 120)
        assert "COMPLETED" in last, last
        walk_id, last = op.motion("MOVE WALKING FORWARD 2 STEPS", 60)
        assert "COMPLETED" in last, last
        assert_motion_sequence(op, walk_id, "COMPLETED")
        assert op.call("DISCONNECT", 3 * rtt).endswith("COMPLETED")
    finally:
        op.close()
    out, err = tool.communicate(timeout=60)
    assert tool.returncode == 0, err
    seen = json.loads(out.strip().splitlines()[-1])
    # What crossed the link: the relay's ground end and the robot's telemetry, after the downlink delay.
    assert "/delay_relay" in seen["nodes"], seen
    assert {"/joint_states", "/odom", "/rcp/transcript"} <= set(seen["topics"]), seen
    assert seen["joint_states"] > 100 and "head_pan" in seen["joint_names"], seen
