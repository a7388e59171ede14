"""An rclpy operator tool for the ground side, run as its own process (in the ground network namespace by
test_two_hosts.py): it listens to the ground DDS domain for a while and prints, as one JSON line, which nodes
it saw, which topics, and how many /joint_states messages crossed the link.

Usage: ground_tool.py DOMAIN SECONDS
"""
import json
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


def main():
    domain, seconds = int(sys.argv[1]), float(sys.argv[2])
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("ground_tool", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    joint_states = []
    node.create_subscription(JointState, "/joint_states", lambda m: joint_states.append(list(m.name)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    print(json.dumps({
        "nodes": sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()),
        "topics": sorted(t for t, _ in node.get_topic_names_and_types()),
        "joint_states": len(joint_states),
        "joint_names": joint_states[-1] if joint_states else [],
    }), flush=True)
    node.destroy_node()
    rclpy.shutdown(context=ctx)


if __name__ == "__main__":
    main()
