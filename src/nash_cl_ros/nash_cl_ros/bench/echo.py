"""The other end of ``bench graph``'s round trip: a process that publishes back on
``bench_pong`` every Float64MultiArray it takes on ``bench_ping``, until SIGINT or SIGTERM.

    python -m nash_cl_ros.bench.echo
"""
from __future__ import annotations


def main() -> None:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = Node("bench_echo")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, "bench_pong", qos)
    node.create_subscription(Float64MultiArray, "bench_ping", pub.publish, qos)
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.5)
    except (KeyboardInterrupt, Exception):  # the benchmark stops it; its end is not a result
        pass


if __name__ == "__main__":
    main()
