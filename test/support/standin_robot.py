"""A stand-in robot that speaks only geometry_msgs: a planar single integrator.

It publishes its pose as geometry_msgs/PoseStamped on ``robot/odom_pose`` at ``rate`` Hz and
integrates the geometry_msgs/Twist it receives on ``robot/cmd_vel``:
    d/dt position.x = linear.x,  d/dt position.y = linear.y  (velocity held between commands).
Used in-process by the tests (``commands`` records every command with its arrival time), or
standalone: python test/support/standin_robot.py [--rate HZ] [--x0 X Y] [--ros-args ...]
"""
from __future__ import annotations

import argparse
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


class StandinRobot(Node):
    def __init__(self, x0=(0.0, 0.0), rate=50.0, reliability=ReliabilityPolicy.RELIABLE, **kwargs):
        super().__init__("standin_robot", **kwargs)
        self.position = [float(x0[0]), float(x0[1])]
        self.velocity = [0.0, 0.0]
        self.commands: list[tuple[float, float, float]] = []  # (time.monotonic(), linear.x, linear.y)
        self.poses: list[tuple[float, float]] = []  # every pose published
        self._last = time.monotonic()
        qos = QoSProfile(depth=10, reliability=reliability)
        self.pose_pub = self.create_publisher(PoseStamped, "robot/odom_pose", qos)
        self.create_subscription(Twist, "robot/cmd_vel", self._on_command, 10)
        self.create_timer(1.0 / rate, self._tick)

    def _advance(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        self.position[0] += self.velocity[0] * dt
        self.position[1] += self.velocity[1] * dt

    def _on_command(self, msg: Twist) -> None:
        self._advance()
        self.velocity = [msg.linear.x, msg.linear.y]
        self.commands.append((time.monotonic(), msg.linear.x, msg.linear.y))

    def _tick(self) -> None:
        self._advance()
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "odom"
        msg.pose.position.x, msg.pose.position.y = self.position
        msg.pose.orientation.w = 1.0
        self.pose_pub.publish(msg)
        self.poses.append(tuple(self.position))


def main(argv=None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=50.0, help="pose rate, Hz (default %(default)s)")
    parser.add_argument("--x0", type=float, nargs=2, default=(0.0, 0.0), help="initial position")
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    try:
        rclpy.spin(StandinRobot(x0=args.x0, rate=args.rate))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
