"""The paper's lunar task (examples/lunar.rcp) run by `rcp --script` through the relay's delayed port, with the
link in simulated seconds, timed by the simulator's clock: shared by the Mars-delay test (test_mars_link.py) and
the delay benchmark (tests/bench/delay_task.py).

Two ways to run it:
- `wait`: the script as written: each line waits for the motion before it to end (the paper's own mode,
  move-and-wait), so every such line costs a round trip;
- `queue`: every line sent at once (` &`), so the robot's queue and the walk's guard do the waiting on the robot's
  side; only the strategy dialogue of the GRAB needs the operator. Its DISCONNECT is left out, since the GRAB's
  USE STRATEGY needs the control lock when it comes.
"""
import math
import subprocess
import time
from pathlib import Path

import yaml

from conftest import REPO, RclpyPeer, binary
from test_mission import SECRET, write_mission

LUNAR = REPO / "examples" / "lunar.rcp"
MODES = ("wait", "queue")


def task_script(mode: str) -> str:
    """The lunar script's lines for `mode`, comments dropped."""
    assert mode in MODES, mode
    lines = [l.strip() for l in LUNAR.read_text().splitlines() if l.strip() and not l.startswith("#")]
    if mode == "queue":
        lines = [l.removesuffix("&").strip() + " &" for l in lines if l != "DISCONNECT"]
    # Every line the robot sends then carries its clock: when each thing happened, in the run's output.
    return "\n".join(["SUBSCRIBE TIME" + (" &" if mode == "queue" else "")] + lines) + "\n"


def write_task_stack(tmp: Path, robot: int, ground: int, time_scale: float, delay_s: float) -> dict:
    """The mission's stack (write_mission) at `time_scale`, with `delay_s` each way in simulated seconds and no
    outage. Two things scale with simulated time and would saturate a two-core machine at 20x, and the task uses
    neither (the operator speaks RCP through the delayed port; detections come from the simulator's camera model,
    not from its rendered frames): the head camera's rendering (8.8 ms a frame, 10 frames a simulated second) is
    off, and the downlink carries the RCP topics only, not the telemetry at 20 times its rate."""
    m = write_mission(tmp, robot, ground)
    scenario = yaml.safe_load(m["scenario"].read_text())
    scenario["launch"]["time_scale"] = time_scale
    m["scenario"].write_text(yaml.safe_dump(scenario, sort_keys=False))
    relay_yaml = tmp / "config" / "delay_relay.yaml"
    relay = yaml.safe_load(relay_yaml.read_text())
    relay["link_time"] = "sim"
    relay["uplink"]["delay_s"] = relay["downlink"]["delay_s"] = delay_s
    relay["uplink"]["outages"] = []
    relay["downlink"]["topics"] = ["/rcp/.*", "/tf_static", "/robot_description"]
    relay_yaml.write_text(yaml.safe_dump(relay, sort_keys=False))
    # The gateway's timeouts are wall-clock seconds: the first CONNECT crosses the uplink after the greeting went
    # down, and the strategy's answer comes a round trip after its question.
    gateway_yaml = tmp / "config" / "gateway.yaml"
    gateway = yaml.safe_load(gateway_yaml.read_text())
    rtt_wall = 2 * delay_s / time_scale
    gateway["auth_timeout_s"] = max(gateway["auth_timeout_s"], rtt_wall + 30)
    gateway["strategy"]["timeout_s"] = max(gateway["strategy"]["timeout_s"], rtt_wall + 60)
    gateway_yaml.unlink()  # a link to the shipped file: replaced by this run's own
    gateway_yaml.write_text(yaml.safe_dump(gateway, sort_keys=False))
    params_yaml = tmp / "config" / "params.yaml"
    params = yaml.safe_load(params_yaml.read_text())
    params["joint_state_sim"]["ros__parameters"]["camera_rate_hz"] = 0.0
    params_yaml.unlink()
    params_yaml.write_text(yaml.safe_dump(params, sort_keys=False))
    return {**m, "time_scale": time_scale, "delay_s": delay_s}


class SimClock:
    """The simulator's /clock as an rclpy peer hears it."""

    def __init__(self, domain: int):
        from rosgraph_msgs.msg import Clock

        self.peer = RclpyPeer(domain, "task_clock")
        self.latest: float | None = None
        self.peer.node.create_subscription(Clock, "/clock", self._on_clock, 10)

    def _on_clock(self, msg):
        with self.peer.lock:
            self.latest = msg.clock.sec + msg.clock.nanosec * 1e-9

    def now(self) -> float:
        """The last simulated time heard."""
        with self.peer.lock:
            assert self.latest is not None, "no /clock sample yet"
            return self.latest

    def wait_running(self, timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.peer.lock:
                if self.latest is not None:
                    return
            time.sleep(0.05)
        raise AssertionError("no /clock from the simulator")

    def close(self):
        self.peer.close()


def run_task(m: dict, mode: str, secret_file: Path, clock: SimClock, timeout: float) -> dict:
    """Runs the task through the delayed port; returns the script's run, its wall and simulated durations, and the
    round trips it took beyond the motions (its simulated time over the round trip, for a reader to compare)."""
    rtt_sim = 2 * m["delay_s"]
    # The script's silence limit: a reply may be a round trip and a long motion away, in wall seconds.
    silence_s = max(120.0, 3 * rtt_sim / m["time_scale"])
    t0, s0 = time.monotonic(), clock.now()
    run = subprocess.run([str(binary("rcp")), f"127.0.0.1:{m['relay_port']}", "--profile", "operator",
                          "--secret-file", str(secret_file), "--colour", "never", "--wait-s", str(silence_s),
                          "--script", "-", "--strategy", "best"],
                         input=task_script(mode), capture_output=True, text=True, timeout=timeout)
    t1, s1 = time.monotonic(), clock.now()
    return {"run": run, "wall_s": t1 - t0, "sim_s": s1 - s0, "rtt_sim_s": rtt_sim}


def antenna_at_drop_site(m: dict, truth) -> tuple[bool, str]:
    """Whether the antenna lies on the floor at the drop site, by the simulator's truth."""
    down = truth.object("antenna")
    sx, sy = m["drop_site"]["position_m"][:2]
    ok = abs(down[2]) < 0.01 and math.hypot(down[0] - sx, down[1] - sy) < 0.3
    return ok, f"antenna at {down}, drop site at {sx},{sy}"


def secret_file(tmp: Path) -> Path:
    p = tmp / "secret"
    p.write_text(f"{SECRET}\n")
    return p
