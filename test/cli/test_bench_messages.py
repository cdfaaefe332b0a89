"""bench messages runs and prints its table for every hot message type (the structure of the
output, not the speed), and its hand-written CDR of the raw path agrees with rclpy's."""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
TYPES = ("State", "Control", "ActorWeights", "ActorWeightsBundle")
NUMBER = r"(\d+\.\d+|nan)"


def test_bench_messages_quick_prints_every_part_and_the_ratios_of_all_four_types(ros_domain):
    """Part (c) publishes through Fast DDS: on the test's own domain."""
    result = subprocess.run([sys.executable, "-m", "nash_cl_ros", "bench", "messages", "--quick"],
                            capture_output=True, text=True, cwd=ROOT, env=dict(os.environ), timeout=120)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    out = result.stdout
    assert re.search(r"load average \d+\.\d+ \d+\.\d+ \d+\.\d+", out), out
    for part in ("(a) filling a message", "(b) rclpy.serialization", "(c) publish -> take through Fast DDS",
                 "(d) on receipt"):
        assert part in out, out
    lines = out.splitlines()
    for name in TYPES:
        # One table row per part: (a) new, reused, ratio; (b) 7 columns | 3; (c) 3 x (3 + 2 ratios) columns
        # with two "|" separators; (d) 3 + 1 ratio | 2 + 1 ratio.
        rows = [line for line in lines if line.split(" ", 1)[0] == name]
        assert len(rows) == 4, (name, rows)
        fill, serial, receipt, dds = rows  # (c) runs last: the in-process parts first
        assert len(re.findall(NUMBER, fill)) == 3, fill
        assert int(serial.split()[1]) > 0 and serial.count("|") == 1 and len(re.findall(NUMBER, serial)) == 9, serial
        assert dds.count("|") == 2 and len(re.findall(NUMBER, dds)) == 13, dds
        assert receipt.count("|") == 1 and len(re.findall(NUMBER, receipt)) == 7, receipt
        summary = [line for line in lines if line.startswith(name + ": ")]
        assert len(summary) == 1, (name, summary)
        for ratio in ("fill reused/new", "round trip raw/typed", "bare/typed", "publish raw/typed", "take raw/typed",
                      "frombuffer/array"):
            assert re.search(re.escape(ratio) + " " + NUMBER, summary[0]), (ratio, summary[0])
        for cost in ("serialize", "deserialize"):
            assert re.search(cost + " " + NUMBER + " us", summary[0]), (cost, summary[0])
        # The DDS part took real samples: no "nan" among the round-trip, publish and take figures.
        assert "nan" not in dds, dds


@pytest.fixture
def clock(ros_context):
    from rclpy.node import Node

    node = Node("bench_messages_test", context=ros_context)
    yield node.get_clock()
    node.destroy_node()


def test_the_raw_path_cdr_agrees_with_rclpy(clock):
    from rclpy.serialization import deserialize_message, serialize_message

    from nash_cl_ros.bench import messages

    messages.check_codec(clock)  # the default sizes, both ways
    # Other sizes and a longer frame id: another layout is compiled, the padding moves.
    values = messages.sample_values("State", step=2 ** 40)
    values.update(frame_id="a_longer_game_name", x=np.array([0.5, 1.5, -2.5]), applied_controls=np.array([]),
                  sec=12, nanosec=999999999)
    codec = messages.CDR("State")
    msg = deserialize_message(codec.pack(values), messages.message_class("State"))
    assert (msg.header.frame_id, msg.step, list(msg.x), list(msg.applied_controls)) == \
        ("a_longer_game_name", 2 ** 40, [0.5, 1.5, -2.5], [])
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 999999999)
    back = codec.unpack(serialize_message(msg))
    assert back["step"] == 2 ** 40 and back["x"].tolist() == [0.5, 1.5, -2.5] and back["frame_id"] == "a_longer_game_name"
    # A State with refusals listed is not for the raw path.
    msg.rejected_reasons, msg.rejected_counts = ["wrong_size"], [3]
    with pytest.raises(ValueError):
        codec.unpack(serialize_message(msg))
    bundle = messages.sample_values("ActorWeightsBundle")
    bundle["present"] = [True, False]
    decoded = messages.CDR("ActorWeightsBundle").unpack(messages.CDR("ActorWeightsBundle").pack(bundle))
    assert decoded["present"].tolist() == [True, False] and decoded["source_steps"].tolist() == [7, 7]
    assert decoded["actor_weights"].tolist() == bundle["actor_weights"].tolist()
