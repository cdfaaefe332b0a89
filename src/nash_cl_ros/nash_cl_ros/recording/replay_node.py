"""replay: republishes a recording on its original topics, types and timing (like ros2 bag play).

ROS parameters: ``bag`` (bag directory or .mcap file), ``rate`` (time scale; 0 = as fast
as possible), ``topics`` (names to replay, absolute or relative such as ``state``; empty =
all), ``loop``, ``wait_for_subscribers`` (start once this many subscriptions are matched on
every replayed topic), ``ack_timeout`` (s to wait at the end for reliable subscribers).

/clock: a recording of the graph holds the plant's /clock (simulated time), which is
republished like any topic; a recording without one gets /clock from its receive times.
Messages go out as the recorded bytes, so nothing is decoded or re-encoded.
"""
from __future__ import annotations

import importlib
import sys
import time

import yaml
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .bag import BagError, BagReader
from ..graph.lifecycle import Finisher
from ..graph.process import STOP, run_in_process, run_node

# Publishers keep at least this many samples: replaying faster than subscribers take
# must not overwrite what is not yet delivered (the contract's /clock keeps only 10).
MIN_DEPTH = 1000


def message_class(type_name: str):
    package, _, name = type_name.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed here, cannot replay it") from None


def qos_from_metadata(text: str) -> QoSProfile:
    """The first offered QoS of a channel's ``offered_qos_profiles`` (rosbag2 YAML)."""
    try:
        profiles = yaml.safe_load(text) if text else None
        offered = profiles[0] if profiles else {}
    except (yaml.YAMLError, TypeError, IndexError, KeyError):
        offered = {}
    reliability = {"best_effort": ReliabilityPolicy.BEST_EFFORT}.get(offered.get("reliability"), ReliabilityPolicy.RELIABLE)
    durability = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(offered.get("durability"), DurabilityPolicy.VOLATILE)
    depth = max(int(offered.get("depth") or 0), MIN_DEPTH)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)


def selected(topic: str, wanted) -> bool:
    return not wanted or any(topic == w or topic.endswith("/" + w.lstrip("/")) for w in wanted)


class ReplayNode(Node):
    def __init__(self, node_name: str = "replay", **kwargs):
        super().__init__(node_name, **kwargs)
        self.bag_path = self.declare_parameter("bag", "").value
        self.rate = float(self.declare_parameter("rate", 1.0).value)
        self.topics = [t for t in self.declare_parameter("topics", [""]).value if t]
        self.loop = bool(self.declare_parameter("loop", False).value)
        self.wait_for = int(self.declare_parameter("wait_for_subscribers", 0).value)
        self.ack_timeout = float(self.declare_parameter("ack_timeout", 10.0).value)
        if not self.bag_path:
            raise BagError("parameter 'bag' (the recording to replay) is required")
        if self.rate < 0:
            raise BagError(f"rate must be >= 0 (0 = as fast as possible), got {self.rate}")
        self.reader = BagReader(self.bag_path)
        self.reader.scan()  # schemas, channels, counts; also says early if the file is cut off
        if self.reader.result.warning:
            self.get_logger().warning(self.reader.result.warning)
        self.publishers_by_topic = {}
        for channel in self.reader.channels.values():
            if not selected(channel.topic, self.topics):
                continue
            schema = self.reader.schemas[channel.schema_id]
            self.publishers_by_topic[channel.topic] = self.create_publisher(
                message_class(schema.name), channel.topic,
                qos_from_metadata(channel.metadata.get("offered_qos_profiles", "")))
        if not self.publishers_by_topic:
            raise BagError(f"none of the topics {self.topics} is in {self.reader.path}")
        self.clock_publisher = None
        if "/clock" not in self.publishers_by_topic:
            from rosgraph_msgs.msg import Clock

            self.clock_publisher = self.create_publisher(Clock, "/clock", 10)
        self.published = 0
        # graph.process ends the process once the recording is played; the playing itself is
        # one callback (it paces itself and looks at the stop request between messages).
        self.finisher = Finisher(self, ack_timeout=0.0, lockstep=False)
        self._start = self.create_timer(0.0, self._play)

    def _play(self) -> None:
        self._start.cancel()
        count = self.play(stop=lambda: STOP.requested)
        print(f"replay: published {count} messages from {self.reader.path}"
              + (" (stopped)" if STOP.requested else ""), file=sys.stderr)
        self.finisher.finish(0)

    def wait_for_subscribers(self, stop=lambda: False) -> None:
        while self.wait_for > 0 and not stop() and any(
                p.get_subscription_count() < self.wait_for for p in self.publishers_by_topic.values()):
            time.sleep(0.01)

    def play_once(self, stop=lambda: False) -> int:
        """Publish every selected message once, paced by the recorded receive times."""
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        first_log = None
        started = time.monotonic()
        count = 0
        for message in self.reader.messages(self.publishers_by_topic):
            if stop():
                break
            if first_log is None:
                first_log = message.log_time
            if self.rate > 0:
                due = started + (message.log_time - first_log) / 1e9 / self.rate
                while not stop():  # sleep in slices: stay responsive to a stop
                    remaining = due - time.monotonic()
                    if remaining <= 0:
                        break
                    time.sleep(min(0.1, remaining))
                if stop():
                    break
            if self.clock_publisher is not None:
                ns = message.log_time
                self.clock_publisher.publish(Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))
            self.publishers_by_topic[message.topic].publish(message.data)
            count += 1
        self.published += count
        return count

    def wait_for_acks(self) -> bool:
        return all(p.wait_for_all_acked(Duration(seconds=self.ack_timeout)) for p in self.publishers_by_topic.values())

    def play(self, stop=lambda: False) -> int:
        self.wait_for_subscribers(stop)
        while True:
            self.play_once(stop)
            if not self.loop or stop():
                break
        if not stop():  # deliver the end of the recording before the process goes
            self.wait_for_acks()
        return self.published


def run_until_signal(make_node, args=None) -> int:
    """Create the node, replay until done or SIGINT/SIGTERM, report; for the CLI, which runs
    it in its own process (graph.process.run_in_process: the stop request only sets a flag,
    rclpy's own handler would invalidate the publishers mid-publish). A BagError goes to the
    CLI, which says it in its own words."""
    return run_in_process([("replay", make_node)], args, passthrough=(BagError,))


def main(args=None) -> None:
    run_node(ReplayNode, args, "replay", errors=(BagError,))


if __name__ == "__main__":
    main()
