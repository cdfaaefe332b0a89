"""A recorder killed mid-run (SIGKILL: no footer, no metadata.yaml) leaves a readable file."""
import collections
import signal
import time

from nash_cl_ros.recording.bag import BagReader
from support.recording_helpers import cli, decoded, run_synthetic, short_params_file

STEPS = 60


def _messages_in_complete_chunks(mcap_file):
    """Independent count with mcap's own StreamReader: messages of every complete chunk."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    count = chunks = 0
    with open(mcap_file, "rb") as handle:
        try:
            for record in StreamReader(handle, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    count += len([r for r in breakup_chunk(record) if type(r).__name__ == "Message"])
                    chunks += 1
        except Exception:  # the end of a killed recording
            pass
    return count, chunks


def test_a_killed_recorder_leaves_every_completed_chunk_readable(ros_context, tmp_path):
    params = short_params_file(tmp_path, duration=STEPS * 0.001)
    out = tmp_path / "killed"

    def kill_once_on_disk(recorder, published):
        # The periodic flush (0.25 s) closes the open chunk: wait until everything published is
        # in the file, then kill the recorder without any chance to finish.
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if out.is_dir() and any(out.glob("*.mcap")):
                if BagReader(out).scan().messages == len(published):
                    break
            time.sleep(0.05)
        recorder.stop(signal.SIGKILL)

    published, recorder = run_synthetic(ros_context, out, STEPS, params, stop_after=kill_once_on_disk,
                                        chunk_size=4096, flush_interval=0.25)
    assert recorder.process.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()
    reader = BagReader(out)
    result = reader.scan()
    (mcap_file,) = out.glob("*.mcap")
    in_chunks, chunks = _messages_in_complete_chunks(mcap_file)
    assert chunks > 1 and result.messages == in_chunks == len(published)
    assert not result.complete and "without a footer" in result.warning
    # Per topic, the file holds exactly what was published, in order.
    read, sent = collections.defaultdict(list), collections.defaultdict(list)
    for message in reader.messages():
        read[message.topic].append(message.data)
    for topic, data in published:
        sent[topic].append(data)
    assert read.keys() == sent.keys()
    for topic in sent:
        assert decoded(topic, read[topic]) == decoded(topic, sent[topic]), topic
    code, out_text, err = cli("info", out)
    assert code == 0 and "warning:" in err and f"Messages:          {len(published)}" in out_text
    code, out_text, err = cli("relearn", out, "--player", "1")
    assert code == 0 and "reproduced exactly" in out_text, out_text + err


MID_RUN_CHUNK = 4096  # bytes of records a chunk holds before it is closed (uncompressed)


def _record_bytes(data) -> int:
    return 31 + len(data)  # an MCAP Message record: opcode, length, channel, sequence, two times, payload


def _unwritten_bytes(published, on_disk: dict) -> int:
    """Record bytes of the published messages that are not in the file. Per topic the file
    holds a prefix of what was published (checked below), so the rest is each topic's tail."""
    per_topic = collections.defaultdict(list)
    for topic, data in published:
        per_topic[topic].append(data)
    return sum(_record_bytes(d) for topic, datas in per_topic.items() for d in datas[on_disk.get(topic, 0):])


def test_a_recorder_killed_mid_chunk_keeps_every_completed_chunk(ros_context, tmp_path):
    """SIGKILL while messages are still flowing and a chunk is open. Chunks are closed only by
    size (flush_interval is an hour): a chunk is closed, and must then be in the file, as soon
    as its records exceed MID_RUN_CHUNK bytes, so once the recorder has taken burst A (40
    steps) at most MID_RUN_CHUNK bytes of it may be missing from the file (its open chunk).
    Then burst B flows; the recorder is frozen (SIGSTOP) halfway through it and killed
    (SIGKILL) while the rest of B is published. Read back: exactly the messages of the
    completed chunks, per topic the published ones in order, all of A but its open chunk,
    none published after the freeze."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from nash_cl_ros.bench.synthetic_run import SyntheticGraph, lockstep_messages
    from nash_cl_ros.core.config.sections import load_params_file
    from support.recording_helpers import NAMESPACE, Recorder

    steps_a, steps_b = 40, 40
    params = short_params_file(tmp_path, duration=(steps_a + steps_b) * 0.001)
    out = tmp_path / "killed_mid_chunk"
    mcap_file = out / f"{out.name}_0.mcap"
    recorder = Recorder(out, params, tmp_path / "recorder.log", chunk_size=MID_RUN_CHUNK, flush_interval=3600.0,
                        compression="none")
    node = Node("synthetic_graph", namespace=NAMESPACE, context=ros_context)
    published = []
    try:
        graph = SyntheticGraph(node)
        graph.wait_for_subscribers()
        messages = lockstep_messages(load_params_file(params), steps_a + steps_b)

        def publish(count):
            for _ in range(count):
                topic, msg = next(messages)
                graph.publish(topic, msg)
                published.append((node.resolve_topic_name(topic), serialize_message(msg)))

        per_step = 3 + 2 * 3  # clock, state, bundle, and per player control, weights, diagnostics
        publish(3 + per_step * steps_a)  # status, the initial weights, then burst A
        burst_a = list(published)
        assert graph.wait_for_acks(), "the recorder did not acknowledge burst A"
        deadline = time.monotonic() + 60
        while True:
            written = mcap_file.exists() and mcap_file.stat().st_size > 8  # past the magic bytes
            on_disk = BagReader(out).scan().counts if written else {}
            missing = _unwritten_bytes(burst_a, on_disk)
            if missing <= MID_RUN_CHUNK:
                break
            assert recorder.process.poll() is None, recorder.output()
            assert time.monotonic() < deadline, (
                f"60 s after burst A ({len(burst_a)} messages) {missing} bytes of it are not in the file; "
                f"only the open chunk, at most {MID_RUN_CHUNK} bytes, may be missing")
            time.sleep(0.05)
        publish(per_step * steps_b // 2)
        recorder.process.send_signal(signal.SIGSTOP)  # mid-run, messages flowing: its last chunk is open
        frozen = len(published)
        publish(per_step * steps_b // 4)  # still flowing when it dies
        recorder.stop(signal.SIGKILL)
        killed = len(published)
        publish(per_step * steps_b // 4)
    finally:
        if recorder.process.poll() is None:
            recorder.process.kill()
            recorder.process.wait()
        node.destroy_node()
    assert recorder.process.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()
    reader = BagReader(out)
    result = reader.scan()
    in_chunks, chunks = _messages_in_complete_chunks(mcap_file)
    assert not result.complete and result.warning
    assert result.messages == in_chunks, "the reader must give every message of every completed chunk"
    assert chunks >= 10  # measured 16-19: A alone spans about 12
    assert _unwritten_bytes(burst_a, result.counts) <= MID_RUN_CHUNK
    assert result.messages <= frozen < killed, (len(burst_a), result.messages, frozen, killed)
    read, sent = collections.defaultdict(list), collections.defaultdict(list)
    for message in reader.messages():
        read[message.topic].append(message.data)
    for topic, data in published:
        sent[topic].append(data)
    for topic in read:
        assert decoded(topic, read[topic]) == decoded(topic, sent[topic][: len(read[topic])]), topic
