"""A recorder matched only after the first steps were published still records them: the graph's
writers keep their history for it (every topic but /clock, which is volatile by contract)."""
from rclpy.node import Node
from rclpy.serialization import serialize_message

from nash_cl_ros.bench.synthetic_run import SyntheticGraph, lockstep_messages
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.graph.topics import CLOCK, DIAGNOSTICS
from nash_cl_ros.recording.bag import BagReader
from support.recording_helpers import NAMESPACE, Recorder, decoded, short_params_file

STEPS = 30
BEFORE_RECORDER = 10  # steps published with no recorder there


def test_a_recorder_that_joins_late_gets_what_was_published_before(ros_context, tmp_path):
    params = short_params_file(tmp_path, duration=STEPS * 0.001)
    node = Node("synthetic_graph", namespace=NAMESPACE, context=ros_context)
    recorder, steps_begun, published = None, 0, {}
    try:
        graph = SyntheticGraph(node)
        for topic, msg in lockstep_messages(load_params_file(params), STEPS):
            if topic == CLOCK:  # each step begins with its /clock
                steps_begun += 1
                if steps_begun > BEFORE_RECORDER and recorder is None:
                    recorder = Recorder(tmp_path / "run", params, tmp_path / "recorder.log")
                    graph.wait_for_subscribers()
            if topic != CLOCK or recorder is not None:
                published.setdefault(node.resolve_topic_name(topic), []).append(serialize_message(msg))
            graph.publish(topic, msg)
        assert graph.wait_for_acks(), "the recorder did not acknowledge every message"
        assert recorder.stop() == 0, recorder.output()
    finally:
        if recorder is not None and recorder.process.poll() is None:
            recorder.process.kill()
            recorder.process.wait()
        node.destroy_node()
    reader = BagReader(tmp_path / "run")
    assert reader.scan().counts == {topic: len(messages) for topic, messages in published.items()}
    diagnostics = f"{NAMESPACE}/{DIAGNOSTICS}"
    recorded = decoded(DIAGNOSTICS, [m.data for m in reader.messages([diagnostics])])
    assert [(d.player, d.step) for d in recorded] == [(d.player, d.step) for d in decoded(DIAGNOSTICS, published[diagnostics])]
    assert recorded[0].step == 1  # the first diagnostics, sent before the recorder existed
