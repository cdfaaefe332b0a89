"""A recorder killed mid-run (SIGKILL: no footer, no metadata.yaml) leaves a readable file."""
import collections
import signal
import time

from nash_cl_ros.recording.bag import BagReader
from recording_helpers import cli, decoded, run_synthetic, short_params_file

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
