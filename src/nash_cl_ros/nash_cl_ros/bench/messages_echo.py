"""The other end of ``bench messages`` part (c): for every hot message type and mode
(``messages.echo_topics``), a process that answers each ping on its pong topic (typed: the
message taken and published again; raw: unpacked and packed again; bytes: the same bytes
back) and takes a sink topic without answering, until SIGINT or SIGTERM.

    python -m nash_cl_ros.bench.messages_echo
"""
from __future__ import annotations


def main() -> None:
    import rclpy
    from rclpy.node import Node

    from ..graph import topics
    from ..graph.lifecycle import make_executor
    from .messages import CDR, TYPES, echo_topics, message_class

    rclpy.init()
    node = Node("bench_messages_echo")
    for name in TYPES:
        cls, codec = message_class(name), CDR(name)
        for mode, ping, pong in echo_topics(name):
            pub = node.create_publisher(cls, pong, topics.LOCKSTEP_QOS)
            if mode == "typed":
                callback = pub.publish  # take the typed message, publish it back
            elif mode == "raw":  # what a raw node would do: decode the fields, pack the answer
                callback = (lambda data, pub=pub, codec=codec: pub.publish(codec.pack(codec.unpack(data))))
            else:
                callback = pub.publish  # bytes in, the same bytes out
            node.create_subscription(cls, ping, callback, topics.LOCKSTEP_QOS, raw=(mode != "typed"))
            # The sink: taken (typed: converted) and dropped, so a publish there is not answered.
            node.create_subscription(cls, ping.replace("/ping", "/sink"), lambda _: None, topics.LOCKSTEP_QOS,
                                     raw=(mode != "typed"))
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, Exception):  # the benchmark stops it; its end is not a result
        pass


if __name__ == "__main__":
    main()
