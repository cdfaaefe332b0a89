"""Helpers for the recording tests: the recorder as a process, a synthetic lockstep run, the CLI."""
import os
import signal
import subprocess
from pathlib import Path

import yaml

from support.cli import run_cli

ROOT = Path(__file__).resolve().parents[2]
# A namespace of this test run: another graph sharing the ROS domain cannot mix in (but /clock).
NAMESPACE = f"/nash_cl_rec{os.getpid()}"
STEPS = 120  # < the lockstep QoS depth (1000): nothing can be overwritten before it is taken
CHUNK_SIZE = 8192  # small chunks: a short run still spans many of them


def recorder_executable() -> str:
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("nash_cl_ros"), "lib", "nash_cl_ros", "recorder")


def short_params_file(directory: Path, duration: float, source: str = "two_player.yaml") -> Path:
    """config/two_player.yaml (or ``source``) with a shorter run.duration."""
    document = yaml.safe_load((ROOT / "config" / source).read_text())
    document["/**"]["ros__parameters"]["run"]["duration"] = duration
    path = directory / "params.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


class Recorder:
    """The installed recorder as a separate process, in the graph's namespace."""

    def __init__(self, output_dir: Path, params_file: Path, log: Path, **params):
        args = [recorder_executable(), "--ros-args", "-r", f"__ns:={NAMESPACE}",
                "-p", f"output_dir:={output_dir}", "-p", f"params_file:={params_file}"]
        for key, value in params.items():
            args += ["-p", f"{key}:={value}"]
        self.log = log
        self._log_handle = open(log, "w")
        self.process = subprocess.Popen(args, stdout=self._log_handle, stderr=subprocess.STDOUT)

    def stop(self, sig=signal.SIGINT, timeout=60.0) -> int:
        self.process.send_signal(sig)
        try:
            return self.process.wait(timeout)
        finally:
            self._log_handle.close()

    def output(self) -> str:
        return self.log.read_text()


def run_synthetic(ros_context, out_dir: Path, steps: int, params_file: Path, stop_after=None, **recorder_params):
    """Publish ``steps`` lockstep steps with a recorder running; returns (published, recorder).

    ``stop_after`` (callable(recorder, published)) replaces the normal SIGINT stop."""
    import rclpy
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.bench.synthetic_run import SyntheticGraph, lockstep_messages

    config = load_params_file(params_file)
    recorder = Recorder(out_dir, params_file, out_dir.parent / f"{out_dir.name}.log", **recorder_params)
    node = Node("synthetic_graph", namespace=NAMESPACE, context=ros_context)
    try:
        graph = SyntheticGraph(node)
        graph.wait_for_subscribers()
        published = []
        for topic, msg in lockstep_messages(config, steps):
            graph.publish(topic, msg)
            published.append((node.resolve_topic_name(topic), serialize_message(msg)))
        assert graph.wait_for_acks(), "the recorder did not acknowledge every message"
        if stop_after is None:
            assert recorder.stop() == 0, recorder.output()
        else:
            stop_after(recorder, published)
    finally:
        if recorder.process.poll() is None:
            recorder.process.kill()
            recorder.process.wait()
        node.destroy_node()
    return published, recorder


def cli(*args, cwd=None):
    """python -m nash_cl_ros ARGS, in-process (support.cli): (returncode, stdout, stderr)."""
    return run_cli(*args, cwd=cwd)


def decoded(topic: str, payloads) -> list:
    """Messages of a graph topic from their CDR bytes. Compare these, not bytes: padding bytes
    differ between serialize_message (unset) and the wire (zeros)."""
    from rclpy.serialization import deserialize_message

    from nash_cl_ros.graph.topics import GRAPH_TOPICS

    types = {name.lstrip("/"): msg_type for name, (msg_type, _) in GRAPH_TOPICS.items()}
    msg_type = types["clock" if topic == "/clock" else topic.rsplit("/", 1)[-1]]
    return [deserialize_message(bytes(d), msg_type) for d in payloads]


def copy_recording(bag_dir: Path, out_dir: Path, edit) -> Path:
    """A copy of a recording written by BagWriter: the schemas, QoS and metadata as recorded,
    each message passed through ``edit(message) -> (data, log_time)``, or None to leave it out."""
    from nash_cl_ros.recording.bag import BagReader, BagWriter

    reader = BagReader(bag_dir)
    messages = list(reader.messages())
    writer = BagWriter(out_dir)
    for channel in reader.channels.values():
        schema = reader.schemas[channel.schema_id]
        writer.add_topic(channel.topic, schema.name, yaml.safe_load(channel.metadata["offered_qos_profiles"]),
                         definition=schema.data.decode())
    for message in messages:
        edited = edit(message)
        if edited is not None:
            data, log_time = edited
            writer.write(message.topic, data, log_time, message.publish_time)
    for name, metadata in reader.metadata.items():
        if name != "rosbag2":  # close() writes its own
            writer.add_metadata(name, metadata)
    writer.close()
    return out_dir


def tampered_copy(bag_dir: Path, out_dir: Path, topic_suffix: str, player: int, step: int, change) -> Path:
    """A copy of a recording in which the message of ``topic_suffix`` (``diagnostics``,
    ``actor_weights``) of ``player`` at ``step`` is replaced by ``change(msg)``'s edit of it."""
    from rclpy.serialization import deserialize_message, serialize_message

    hits = []

    def edit(message):
        data = message.data
        if message.topic.endswith("/" + topic_suffix):
            msg = decoded(message.topic, [data])[0]
            if msg.player == player and msg.step == step:
                change(msg)
                data = serialize_message(msg)
                hits.append(deserialize_message(data, type(msg)))
        return data, message.log_time

    copy_recording(bag_dir, out_dir, edit)
    assert len(hits) == 1, f"{len(hits)} messages of {topic_suffix}, player {player}, step {step} in {bag_dir}"
    return out_dir
