"""recorder: writes every graph topic into a rosbag2 bag (MCAP) while the game runs.

ROS parameters: ``output_dir`` (bag directory to create; default runs/<UTC timestamp>/),
``params_file`` (the run's params file, stored in the recording), ``chunk_size`` (bytes),
``flush_interval`` (s: a chunk is closed at least this often, bounding what a crash loses),
``compression`` (zstd | lz4 | none), ``executor`` (events | single), ``writer`` (inline |
thread: where the bag is written; inline, between spins, avoids the GIL hand-over a writer
thread costs and records twice the rate), ``nice`` (priority decrease, default 10: the
recorder yields the CPU to the lockstep loop). Any ``run.*`` parameter given (``-p run.duration:=0.5``,
as the launcher gives the other nodes on top of the params file) is stored with the params
file as ``run_overrides``, so that the recording says how the run was really configured.

Callbacks only queue the serialized bytes; the main loop writes the queue between spins
(packing, compressing a chunk about every MiB), so a callback never waits for the disk and
the middleware holds what arrives meanwhile (subscription depth >= 1000 per topic). SIGINT/SIGTERM end the recording:
the recorder first takes what is still on its way (until the topics are quiet), then writes
the footer and metadata.yaml.
"""
from __future__ import annotations

import collections
import copy
import datetime
import os
import socket
import sys
import threading
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.node import Node

from .. import __version__
from .bag import BagError, BagWriter, header_stamp_ns, qos_dict
from ..graph.process import run_node
from ..graph.topics import CLOCK, GRAPH_TOPICS, STATE

# After the stop signal: keep taking messages until none came for this long ...
QUIET_S = 0.15
# ... but no longer than this (the launcher sends SIGTERM after its own timeout).
DRAIN_LIMIT_S = 5.0
# Our subscriptions keep at least this many samples per topic (the contract's /clock has 10):
# the middleware holds what arrives while the executor is busy, so a short stall loses nothing.
MIN_DEPTH = 1000


def default_output_dir(now: datetime.datetime | None = None) -> str:
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return os.path.join("runs", now.strftime("%Y%m%dT%H%M%SZ"))


class RecorderNode(Node):
    def __init__(self, **kwargs):
        kwargs.setdefault("allow_undeclared_parameters", True)
        kwargs.setdefault("automatically_declare_parameters_from_overrides", True)  # run.* overrides
        super().__init__("recorder", **kwargs)
        started = datetime.datetime.now(datetime.timezone.utc)
        self.started_ns = time.time_ns()
        output_dir = self._param("output_dir", "") or default_output_dir(started)
        params_file = self._param("params_file", "")
        chunk_size = int(self._param("chunk_size", 1 << 20))
        flush_interval = float(self._param("flush_interval", 1.0))
        compression = str(self._param("compression", "zstd"))
        overrides = {name: parameter.value for name, parameter in self.get_parameters_by_prefix("run").items()}
        params_text = ""
        if params_file:
            try:
                params_text = Path(params_file).read_text()
            except OSError as exc:
                raise BagError(f"params_file {params_file}: {exc.strerror}") from None
        try:
            self.bag = BagWriter(output_dir, chunk_size=chunk_size, compression=compression,
                                 flush_interval_s=flush_interval, library=f"nash_cl_ros {__version__} recorder")
        except OSError as exc:  # a directory that cannot be made: one line, not a traceback
            raise BagError(f"output_dir {output_dir}: {exc.strerror}") from None
        self.output_dir = output_dir
        self.run_info = {
            "params_file": str(Path(params_file).resolve()) if params_file else "",
            "params": params_text,
            "run_overrides": yaml.safe_dump(overrides, default_flow_style=True).strip() if overrides else "",
            "version": __version__,
            "start_time": started.isoformat(),
            "start_time_ns": str(self.started_ns),
            "namespace": self.get_namespace(),
            "host": socket.gethostname(),
        }
        self.bag.add_metadata("nash_cl", self.run_info)

        # Callbacks append (topic, bytes, receive time); deque.append is atomic under the GIL.
        self.queue: collections.deque = collections.deque()
        self.received = 0
        self.callback_s = 0.0
        self.writer_busy_s = 0.0
        self._resolved = {}
        self._topics = {**GRAPH_TOPICS, **self._robot_topics()}
        self._stamped = {}  # topic -> its messages begin with a std_msgs/Header (their publish time)
        for name, (msg_type, qos) in self._topics.items():
            resolved = self.resolve_topic_name(name)
            self._resolved[name] = resolved
            type_name = f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"
            self.bag.add_topic(resolved, type_name, [qos_dict(qos)])
            fields = list(msg_type.get_fields_and_field_types().items())
            self._stamped[resolved] = name != CLOCK and bool(fields) and fields[0] == ("header", "std_msgs/Header")
        # rclpy's EventsExecutor (experimental in Jazzy) takes messages about twice as fast as
        # the SingleThreadedExecutor (bench recorder); the latter is the fallback.
        self.executor_kind = str(self._param("executor", "events"))
        self.threaded = str(self._param("writer", "inline")) == "thread"
        self._stop_writer = threading.Event()
        self._wake = threading.Event()
        self._writer_error = None
        self._writer = None
        if self.threaded:
            self._writer = threading.Thread(target=self._write_loop, name="bag_writer", daemon=True)
            self._writer.start()
        # The plant starts when every expected `state` subscriber is matched: subscribe to
        # everything else first, so that no step is missed on the other topics.
        self._raw_subscriptions = []
        for name, (msg_type, qos) in sorted(self._topics.items(), key=lambda item: item[0] == STATE):
            request = copy.copy(qos)
            request.depth = max(qos.depth, MIN_DEPTH)
            self._raw_subscriptions.append(self.create_subscription(
                msg_type, name, self._make_callback(self._resolved[name]), request, raw=True))
        self.get_logger().info(f"recording {len(self._topics)} topics into {output_dir}")
        # What graph.process looks at: throughput, not latency (a recorder that wakes for every
        # message must not preempt the graph's nodes each time, see lifecycle.batch_scheduling);
        # the queue written between spins, at least every 50 ms.
        self.prefers_batch = True
        self.spin_timeout = 0.05
        if not self.threaded:
            self.after_spin = self.write_pending
        # On a machine with fewer cores than graph processes the recorder competes with the
        # lockstep loop for CPU; at a lower priority it runs in the loop's idle time instead
        # and catches up from its subscription queues (bench recorder measures the effect).
        niceness = int(self._param("nice", 10))
        if niceness > 0:
            try:
                os.nice(niceness)
            except OSError:
                pass

    def _param(self, name: str, default):
        if self.has_parameter(name):  # given on the command line (declared automatically)
            return self.get_parameter(name).value
        return self.declare_parameter(name, default).value

    def _robot_topics(self) -> dict:
        """``robot_topics``: a robot's own topics to record beside the graph's, each
        ``TOPIC=pkg/msg/Type:reliability`` (reliability best_effort or reliable, the publisher's
        or weaker); a robot run's launcher gives the bridge's state and command topics."""
        from rclpy.parameter import Parameter
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        if self.has_parameter("robot_topics"):
            entries = self.get_parameter("robot_topics").value or []
        else:
            entries = self.declare_parameter("robot_topics", Parameter.Type.STRING_ARRAY).value or []
        topics = {}
        for entry in entries:
            try:
                name, rest = str(entry).split("=", 1)
                type_name, reliability = rest.rsplit(":", 1)
                package, kind, message = type_name.split("/")
                msg_type = getattr(__import__(f"{package}.{kind}", fromlist=[message]), message)
                policy = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}[reliability]
            except (ValueError, ImportError, AttributeError, KeyError):
                raise BagError(f"robot_topics: {entry!r} is not TOPIC=pkg/msg/Type:reliable|best_effort of an "
                               "installed message type") from None
            topics[name] = (msg_type, QoSProfile(depth=100, reliability=policy))
        return topics

    def _make_callback(self, topic: str):
        append, clock = self.queue.append, time.time_ns
        stamped = self._stamped[topic]

        def callback(data: bytes) -> None:
            append((topic, data, clock(), stamped))
            self.received += 1

        return callback

    def write_pending(self) -> None:
        """Write what the callbacks queued; close the open chunk when it is due."""
        bag, queue = self.bag, self.queue
        started = time.perf_counter()
        while queue:
            topic, data, received, stamped = queue.popleft()
            bag.write(topic, data, received, header_stamp_ns(data) if stamped else received)
        bag.maybe_flush()
        self.writer_busy_s += time.perf_counter() - started

    def _write_loop(self) -> None:
        try:
            while True:
                self._wake.wait(0.05)
                self._wake.clear()
                self.write_pending()
                if self._stop_writer.is_set() and not self.queue:
                    return
        except Exception as exc:  # disk full, ...: say so at the end rather than die silently
            self._writer_error = exc

    def make_executor(self):
        if self.executor_kind == "events":
            try:
                from rclpy.experimental import EventsExecutor
            except ImportError:
                self.get_logger().warning("no rclpy.experimental.EventsExecutor here; using the SingleThreadedExecutor")
            else:
                return EventsExecutor(context=self.context)
        return rclpy.executors.SingleThreadedExecutor(context=self.context)

    def on_stop(self, spin_once, stop) -> None:
        """graph.process, after the stop request: the graph has stopped publishing; take what
        the middleware still holds (until QUIET_S without a message, DRAIN_LIMIT_S at most, or
        at once on a SIGTERM or a second signal), then close the bag."""
        deadline = time.monotonic() + DRAIN_LIMIT_S
        quiet_since, seen = time.monotonic(), self.received
        while not stop.hurry and time.monotonic() < deadline and time.monotonic() - quiet_since < QUIET_S:
            spin_once(0.05)
            if not self.threaded:
                self.write_pending()
            if self.received != seen:
                quiet_since, seen = time.monotonic(), self.received
        info = self.finish()["rosbag2_bagfile_information"]
        print(f"recorder: {info['message_count']} messages in {self.output_dir}", file=sys.stderr)

    def finish(self) -> dict:
        """Write what is queued, then the footer and metadata.yaml."""
        if self._writer is not None:
            self._stop_writer.set()
            self._wake.set()
            self._writer.join()
        else:
            try:
                self.write_pending()
            except Exception as exc:
                self._writer_error = exc
        if self._writer_error is not None:
            raise BagError(f"writing {self.bag.path} failed: {self._writer_error}")
        counts = {t.name: t.count for t in self.bag.topics.values()}
        stopped = time.time_ns()
        self.bag.add_metadata("nash_cl_recorder", {
            "received": self.received,
            "written": self.bag.message_count,
            "stop_time_ns": stopped,
            "writer_busy_s": f"{self.writer_busy_s:.6f}",
            **{f"count:{k}": v for k, v in counts.items()},
        })
        return self.bag.close(custom_data={
            "nash_cl_version": __version__,
            "params_file": self.run_info["params_file"],
            "start_time": self.run_info["start_time"],
        })


def _recorder_options(parser) -> None:
    parser.add_argument("--out", metavar="DIR", help="recording directory to create (the output_dir parameter)")


def _store_params_file(argv: list, options) -> list:
    """--out and the params file the script gives become output_dir and params_file: the file
    is stored, not loaded (graph.process has checked it); the recorder declares only what it
    is given with -p."""
    extra = []
    if options.extras.out:
        extra += ["-p", f"output_dir:={os.path.abspath(options.extras.out)}"]
    files = [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == "--params-file"]
    for _ in files:
        at = argv.index("--params-file")
        del argv[at:at + 2]
    if files and not any(arg.startswith("params_file:=") for arg in argv):
        extra += ["-p", f"params_file:={os.path.abspath(files[0])}"]
    return argv[:-1] + extra + argv[-1:]  # inside the closing "--"


def main(args=None) -> None:
    # The shared run options: scripts/recorder.sh takes run_game's words.
    run_node(RecorderNode, args, "recorder", extra=_recorder_options, rewrite_argv=_store_params_file, errors=(BagError,))


if __name__ == "__main__":
    main()
