"""A peer that matches and never answers: subscriptions of Float64 on ``budget_0`` ..
``budget_2`` (reliable), "ready" on stdout, then spins until stopped. test_finisher freezes it
(SIGSTOP) to hold a node's acknowledgements.

    python test/graph/silent_peer.py
"""
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

TOPICS = [f"budget_{i}" for i in range(3)]


def main() -> None:
    rclpy.init()
    node = Node("silent_peer")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for topic in TOPICS:
        node.create_subscription(Float64, topic, lambda m: None, qos)
    print("ready", flush=True)
    rclpy.spin(node)


if __name__ == "__main__":
    main()
