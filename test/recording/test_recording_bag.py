"""A recorded run read back with the mcap reader and the mcap_ros2 decoder; metadata.yaml; info."""
import collections

import yaml

from nash_cl_ros.recording.report import PLOTS
from support.recording_helpers import NAMESPACE, STEPS, cli, decoded

N = 2  # players of config/two_player.yaml
COMMANDS = ("info", "report", "relearn")  # the commands that read a recording


def expected_counts(steps):
    ns = NAMESPACE
    return {
        f"{ns}/state": steps + 1,
        f"{ns}/control": N * steps,
        f"{ns}/actor_weights": N * (steps + 1),
        f"{ns}/actor_weights_bundle": steps,
        f"{ns}/diagnostics": N * steps,
        f"{ns}/status": 2,
        "/clock": steps,
    }


def test_counts_content_and_schemas_read_back_with_mcap(recorded_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag_dir, published, _ = recorded_run
    (mcap_file,) = bag_dir.glob("*.mcap")
    with open(mcap_file, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        recorded = collections.defaultdict(list)
        decoded_types = set()
        for schema, channel, message, _decoded in reader.iter_decoded_messages():
            recorded[channel.topic].append(message.data)
            decoded_types.add(schema.name)
            assert message.log_time > 0 and message.publish_time > 0
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
    assert summary.statistics.chunk_count > 3  # written in chunks, not in one piece at the end
    # Every schema carries its dependencies and decodes.
    for schema in summary.schemas.values():
        if schema.name.startswith("nash_cl_msgs/"):
            assert "MSG: std_msgs/Header\n" in schema.data.decode()
            assert "MSG: builtin_interfaces/Time\n" in schema.data.decode()
    assert decoded_types == {s.name for s in summary.schemas.values()}
    # Nothing dropped, nothing changed, in publishing order per topic. (The wire form may end
    # in up to 3 bytes of CDR padding that serialize_message leaves out: compare content.)
    assert {t: len(v) for t, v in recorded.items()} == expected_counts(STEPS)
    by_topic = collections.defaultdict(list)
    for topic, data in published:
        by_topic[topic].append(data)
    for topic, sent in by_topic.items():
        assert decoded(topic, recorded[topic]) == decoded(topic, sent), topic


def test_metadata_yaml_has_the_fields_rosbag2_reads(recorded_run):
    bag_dir, _, _ = recorded_run
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    for key in ("duration", "starting_time", "message_count", "topics_with_message_count", "compression_format",
                "compression_mode", "relative_file_paths", "files", "custom_data"):
        assert key in info, key
    assert info["duration"]["nanoseconds"] > 0 and info["starting_time"]["nanoseconds_since_epoch"] > 0
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == expected_counts(STEPS)
    assert info["message_count"] == sum(counts.values())
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"].startswith("RIHS01_")
        (qos,) = meta["offered_qos_profiles"]
        assert qos["reliability"] == "reliable" and qos["history"] == "keep_last"
    assert (bag_dir / info["relative_file_paths"][0]).is_file()
    assert info["files"][0]["message_count"] == info["message_count"]


def test_run_metadata_is_in_the_mcap_file(recorded_run):
    from mcap.reader import make_reader

    import nash_cl_ros

    bag_dir, _, params = recorded_run
    (mcap_file,) = bag_dir.glob("*.mcap")
    with open(mcap_file, "rb") as handle:
        metadata = {m.name: m.metadata for m in make_reader(handle).iter_metadata()}
    run = metadata["nash_cl"]
    assert run["params"] == params.read_text()
    assert run["params_file"] == str(params.resolve())
    assert run["version"] == nash_cl_ros.__version__
    assert run["start_time"].startswith("20") and run["namespace"] == NAMESPACE
    assert yaml.safe_load(run["run_overrides"]) == {"duration": STEPS * 0.001}  # -p run.duration:=...
    assert int(metadata["nash_cl_recorder"]["received"]) == sum(expected_counts(STEPS).values())


def test_info_lists_topics_counts_and_run_metadata(recorded_run):
    bag_dir, _, params = recorded_run
    code, out, err = cli("info", bag_dir)
    assert code == 0, err
    for topic, count in expected_counts(STEPS).items():
        assert f"Topic: {topic} |" in out and f"| Count: {count} |" in out
    assert "Type: nash_cl_msgs/msg/LearningDiagnostics" in out
    assert f"Messages:          {sum(expected_counts(STEPS).values())}" in out
    assert "Duration:" in out and str(params.resolve()) in out
    assert "warning" not in err


def test_a_file_that_is_not_mcap_gives_a_one_line_error(tmp_path):
    bogus = tmp_path / "notes.mcap"
    bogus.write_text("hello, this is not a recording\n")
    for command in COMMANDS:
        extra = ["--player", "1"] if command == "relearn" else []
        code, out, err = cli(command, bogus, *extra)
        assert code != 0
        assert "Traceback" not in err
        assert len(err.strip().splitlines()) == 1 and "not an MCAP file" in err, err
    code, _, err = cli("info", tmp_path / "missing")
    assert code != 0 and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def cut_mid_chunk(bag_dir, out_dir, chunk_number=None):
    """A copy of the recording cut in the middle of its chunk ``chunk_number`` (default: the
    middle chunk), without metadata.yaml: returns (path, number of messages before the cut)."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader, breakup_chunk
    from mcap.records import Chunk, Message

    (mcap_file,) = bag_dir.glob("*.mcap")
    data = mcap_file.read_bytes()
    with open(mcap_file, "rb") as handle:
        indexes = make_reader(handle).get_summary().chunk_indexes
    if chunk_number is None:
        chunk_number = len(indexes) // 2
    with open(mcap_file, "rb") as handle:
        chunks = [r for r in StreamReader(handle, emit_chunks=True).records if isinstance(r, Chunk)]
    before = sum(sum(isinstance(r, Message) for r in breakup_chunk(c)) for c in chunks[:chunk_number])
    index = indexes[chunk_number]
    out_dir.mkdir()
    cut = out_dir / mcap_file.name
    cut.write_bytes(data[: index.chunk_start_offset + index.chunk_length // 2])
    return cut, before


def test_a_truncated_file_gives_every_earlier_message_with_a_warning(recorded_run, tmp_path):
    bag_dir, _, _ = recorded_run
    cut, before = cut_mid_chunk(bag_dir, tmp_path / "cut", chunk_number=None)
    assert before > 0
    for target in (cut.parent, cut):
        code, out, err = cli("info", target)
        assert code == 0, err
        assert f"Messages:          {before}" in out
        assert "warning:" in err and "cut off" in err and "Traceback" not in err
        assert f"Topic: {NAMESPACE}/state |" in out
    code, out, err = cli("report", cut.parent)
    assert code == 0, err
    assert "warning:" in err and "cut off" in err and "Traceback" not in err
    assert f"{before} messages (cut off)" in out and "critic" in out
    assert all((cut.parent / "report" / f"{name}.png").stat().st_size > 5000 for name in PLOTS)
    # What is there is still exactly what the learner computed. The recorder's interleaving
    # of topics is the middleware's (the middle chunk may hold states but no bundle yet), so
    # the cut for relearn is in the first chunk before which State 0, Bundle 0 and player 2's
    # first diagnostics are all in the file: there relearn has one right outcome.
    from mcap.reader import make_reader

    from nash_cl_ros.recording.load import load_recording

    (mcap_file,) = bag_dir.glob("*.mcap")
    with open(mcap_file, "rb") as handle:
        num_chunks = len(make_reader(handle).get_summary().chunk_indexes)
    for chunk in range(1, num_chunks):
        cut, _ = cut_mid_chunk(bag_dir, tmp_path / f"cut_in_chunk_{chunk}", chunk_number=chunk)
        rec = load_recording(cut.parent)
        if 0 in rec.states and 0 in rec.bundles and 1 in rec.diagnostics.get(2, {}):
            break
    else:
        raise AssertionError(f"no chunk of {num_chunks} is preceded by State 0, Bundle 0 and player 2's first diagnostics")
    assert not rec.complete and rec.warning
    code, out, err = cli("relearn", cut.parent, "--player", "2")
    assert code == 0 and "reproduced exactly" in out and "compared with 0 recorded" not in out, out + err
