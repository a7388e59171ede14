"""CPU use of joint_state_sim at a given physics rate (default 100 Hz and 1 kHz), measured from /proc over a
fixed window while a real rclpy node subscribes to /joint_states (so the samples are really serialised and
sent). Prints one line per rate.

    .venv/bin/python tests/bench/sim_cpu.py [--seconds 10] [--rates 100,1000]
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "interop"))
from conftest import binary, free_domain  # noqa: E402

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def measure(rate: float, seconds: float) -> tuple[float, float]:
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState

    domain = free_domain()
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write(f"joint_state_sim:\n  ros__parameters:\n    rate_hz: {rate}\n    tf_rate_hz: 50.0\n")
        params = f.name
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG="warn")
    sim = subprocess.Popen([str(binary("joint_state_sim")), "--params", params], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("sim_cpu_probe", context=ctx)
    got = [0]
    node.create_subscription(JointState, "/joint_states", lambda m: got.__setitem__(0, got[0] + 1), 100)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 30
        while got[0] < 10 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        c0, t0, n0 = cpu_seconds(sim.pid), time.monotonic(), got[0]
        while time.monotonic() - t0 < seconds:
            ex.spin_once(timeout_sec=0.01)
        c1, t1, n1 = cpu_seconds(sim.pid), time.monotonic(), got[0]
        return 100.0 * (c1 - c0) / (t1 - t0), (n1 - n0) / (t1 - t0)
    finally:
        sim.terminate()
        sim.wait(10)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        os.unlink(params)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rates", default="100,1000")
    a = ap.parse_args()
    for r in [float(x) for x in a.rates.split(",")]:
        cpu, recv = measure(r, a.seconds)
        print(f"joint_state_sim at {r:.0f} Hz: {cpu:.1f} % of one core; rclpy received {recv:.0f} joint states/s")


if __name__ == "__main__":
    main()
