"""Every topic of a recording decodes by its own schema text under the exact-name rule of
Foxglove's parser (@foxglove/rosmsg): a dependency section ``MSG: X`` defines the type X
exactly as a field line writes it, and every complex field type has exactly one section.

The parser and the CDR decoder below are written here (no npm in the venv): they read only
the schema text stored in the MCAP file, so a schema that names its sections differently
from its field lines, or misses one, fails here as it fails in Foxglove Studio.
The Foxglove layout shipped in config/ is checked against the topics of the same recording.
"""
import json
import re
import struct
from pathlib import Path

from support.recording_helpers import NAMESPACE, decoded

PRIMITIVE_FORMATS = {
    "bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
    "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d",
}
LAYOUT = Path(__file__).resolve().parents[2] / "config" / "foxglove_layout.json"


def parse_schema(root_name: str, text: str) -> dict:
    """Type name -> [(field type, array: None | -1 (unbounded) | size, field name)].
    The root is keyed by ``root_name``; sections by their ``MSG:`` header, exactly."""
    sections = re.split(r"^=+\s*$", text, flags=re.M)
    types, referenced = {}, set()
    for index, section in enumerate(sections):
        lines = [line.split("#", 1)[0].strip() for line in section.splitlines()]
        lines = [line for line in lines if line]
        if index == 0:
            name = root_name
        else:
            assert lines[0].startswith("MSG: "), f"section {index} has no MSG: header"
            name = lines.pop(0)[5:].strip()
        package = name.split("/")[0]
        fields = []
        for line in lines:
            field_type, rest = line.split(None, 1)
            if re.match(r"^\w+\s*=", rest):
                continue  # a constant
            match = re.match(r"^([\w/]+)(?:<=\d+)?(\[(\d*)\])?$", field_type)
            assert match, f"cannot parse field type {field_type!r}"
            base, array = match.group(1), None if match.group(2) is None else int(match.group(3) or -1)
            if base not in PRIMITIVE_FORMATS and base not in ("string", "wstring"):
                if "/" not in base:
                    base = f"{package}/{base}"
                referenced.add(base)
            fields.append((base, array, rest.split()[0]))
        assert name not in types, f"two definitions of {name}"
        types[name] = fields
    for name in types:
        if name != root_name:
            assert name in referenced, f"section MSG: {name} matches no field type (referenced: {sorted(referenced)})"
    for name in referenced:
        assert name in types, f"Expected 1 top level type definition for '{name}' but found 0"
    return types


class Cdr:
    """Little-endian plain CDR (the encapsulation ROS 2 uses), aligned from after the 4-byte header."""

    def __init__(self, data: bytes):
        assert data[:2] == b"\x00\x01", "not little-endian CDR"
        self.data, self.offset = data, 4

    def align(self, size):
        self.offset += (-(self.offset - 4)) % size

    def primitive(self, kind):
        fmt = PRIMITIVE_FORMATS[kind]
        size = struct.calcsize(fmt)
        self.align(size)
        (value,) = struct.unpack_from("<" + fmt, self.data, self.offset)
        self.offset += size
        return value

    def string(self):
        length = self.primitive("uint32")
        value = self.data[self.offset:self.offset + length - 1].decode()
        self.offset += length
        return value


def decode(types: dict, name: str, reader: Cdr) -> dict:
    out = {}
    for base, array, field in types[name]:
        def one():
            if base == "string":
                return reader.string()
            if base in PRIMITIVE_FORMATS:
                return reader.primitive(base)
            return decode(types, base, reader)
        if array is None:
            out[field] = one()
        else:
            count = reader.primitive("uint32") if array < 0 else array
            out[field] = [one() for _ in range(count)]
    return out


def as_dict(msg):
    """An rclpy message as nested plain values, to compare with the decoder's output."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: as_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, "tolist"):
        return [as_dict(v) for v in (msg.tolist() if hasattr(msg, "tolist") else msg)]
    return msg


def test_every_topic_decodes_by_its_own_schema_with_exact_type_names(recorded_run):
    from mcap.reader import make_reader

    bag_dir, _, _ = recorded_run
    (mcap_file,) = bag_dir.glob("*.mcap")
    counts, payloads = {}, {}
    with open(mcap_file, "rb") as handle:
        reader = make_reader(handle)
        for schema, channel, message in reader.iter_messages():
            types = parse_schema(schema.name, schema.data.decode())
            value = decode(types, schema.name, Cdr(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            payloads.setdefault(channel.topic, []).append((value, message.data))
    assert len(counts) == 7 and all(counts.values())
    # What the exact-name decoder reads is what rclpy reads from the same bytes.
    for topic, items in payloads.items():
        for (value, data), msg in zip(items[:5], decoded(topic, [data for _, data in items[:5]])):
            assert value == as_dict(msg), topic


def test_the_parser_refuses_what_foxglove_refuses():
    import pytest

    bad = "std_msgs/Header header\n" + "=" * 80 + "\nMSG: std_msgs/msg/Header\nuint32 x\n"
    with pytest.raises(AssertionError, match="std_msgs/Header"):
        parse_schema("pkg/msg/T", bad)


def test_the_foxglove_layout_is_json_and_names_recorded_topics(recorded_run):
    layout = json.loads(LAYOUT.read_text())
    bag_dir, _, _ = recorded_run
    from mcap.reader import make_reader

    (mcap_file,) = bag_dir.glob("*.mcap")
    with open(mcap_file, "rb") as handle:
        recorded = {c.topic for c in make_reader(handle).get_summary().channels.values()}
    named = set(re.findall(r'"(/[\w/]+)[{.]', json.dumps(layout)))
    # The layout names topics of a default run (namespace /nash_cl, see run_game.sh); the
    # recording fixture runs under NAMESPACE: compare the topic names under it.
    assert named, "the layout names no topic"
    relative = {t.removeprefix("/nash_cl/") for t in named}
    assert relative <= {t.removeprefix(NAMESPACE + "/") for t in recorded}, (relative, recorded)
    assert {"diagnostics"} <= relative
