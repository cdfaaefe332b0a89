"""rosbag2 bags in MCAP without rosbag2: writer, message definitions, metadata.yaml, tolerant reader.

A bag is a directory with ``metadata.yaml`` (rosbag2 Jazzy, version 9) and one ``.mcap``
file (profile ``ros2``, schemas ``ros2msg``, messages ``cdr``), so ``ros2 bag info/play``
and any MCAP reader open it. No rclpy here: the recorder and replay nodes wrap this.

Loss on a crash is bounded: messages go into chunks of about ``chunk_size`` bytes, and a
chunk is also closed every ``flush_interval_s`` seconds; the file then holds every closed
chunk, and ``BagReader`` reads a file up to its first incomplete record.
"""
from __future__ import annotations

import io
import re
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional

import yaml

from ..core.errors import ConfigError

MCAP_MAGIC = b"\x89MCAP0\r\n"
METADATA_FILE = "metadata.yaml"
SEPARATOR = "=" * 80
# rmw's "infinite" duration as rosbag2 writes it for publishers that set none.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}


class BagError(ConfigError):
    """A recording that cannot be read or written; the message is one line naming what is wrong.
    (A ConfigError, so the CLI prints it as one line, like any other bad input.)"""

    def __init__(self, problem: str):
        super().__init__("recording", problem)


class NotMcapError(BagError):
    pass


# ---------------------------------------------------------------------------- QoS


def qos_dict(profile) -> dict:
    """An rclpy QoSProfile (duck-typed) as the dict rosbag2 Jazzy writes for an offered QoS."""

    def policy(value) -> str:
        name = getattr(value, "name", str(value))
        return name.lower()

    def duration(value) -> dict:
        ns = int(getattr(value, "nanoseconds", 0) or 0)
        return dict(INFINITE) if ns == 0 else {"sec": ns // 10**9, "nsec": ns % 10**9}

    return {
        "history": policy(profile.history),
        "depth": int(profile.depth),
        "reliability": policy(profile.reliability),
        "durability": policy(profile.durability),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": policy(profile.liveliness),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles: list) -> str:
    """The YAML text of a list of QoS dicts (MCAP channel metadata ``offered_qos_profiles``)."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False)


# ---------------------------------------------------------------- message definitions


def _interface_file(type_name: str, suffix: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    package, _, name = type_name.partition("/msg/")
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, LookupError, ValueError):
        raise BagError(f"message package {package!r} of {type_name} is not installed (AMENT_PREFIX_PATH)") from None
    path = share / "msg" / f"{name}{suffix}"
    if not path.is_file():
        raise BagError(f"no definition of {type_name}: {path} does not exist")
    return path


def _normalise(type_token: str, package: str) -> Optional[str]:
    """A field's type as a dependency section names it: 'std_msgs/Header' stays as written
    (so does 'std_msgs/msg/Header'), a bare 'Foo' of the same package becomes 'pkg/Foo';
    primitives -> None. rosbag2 (local_message_definition_source.cpp) heads each section with
    the name exactly as the field line writes it, and Foxglove's parser (@foxglove/rosmsg)
    requires that exact match."""
    base = re.sub(r"\[.*\]$", "", type_token)  # arrays
    base = re.sub(r"<=\d+$", "", base)  # bounded strings
    if base in PRIMITIVES:
        return None
    if "/" not in base:
        return f"{package}/{base}"
    return base


def _full_name(type_name: str) -> str:
    """'std_msgs/Header' or 'std_msgs/msg/Header' -> 'std_msgs/msg/Header' (the interface)."""
    pkg, _, rest = type_name.partition("/")
    return f"{pkg}/msg/{rest.split('/')[-1]}"


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as written (see _normalise), in order of first use."""
    found = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].strip().split(None, 1)
        if len(tokens) < 2 or re.match(r"^\w+\s*=", tokens[1]):  # blank, or a constant
            continue
        dep = _normalise(tokens[0], package)
        if dep and dep not in found:
            found.append(dep)
    return found


def message_definition(type_name: str) -> str:
    """Full ros2msg text of ``pkg/msg/Type`` with every dependency (recursively) appended as
    rosbag2 does: ``====...==== / MSG: pkg/Dep`` sections (the name as the field line writes
    it), each type once."""
    root = _interface_file(type_name, ".msg").read_text()
    parts, seen, pending = [root.rstrip("\n")], {_full_name(type_name)}, dependencies(root, type_name.split("/")[0])
    while pending:
        dep = pending.pop(0)
        if _full_name(dep) in seen:
            continue
        seen.add(_full_name(dep))
        text = _interface_file(_full_name(dep), ".msg").read_text()
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}")
        pending.extend(d for d in dependencies(text, dep.split("/")[0]) if _full_name(d) not in seen)
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """RIHS01 type description hash from the interface's generated .json ('' if not there)."""
    try:
        import json

        document = json.loads(_interface_file(type_name, ".json").read_text())
    except (BagError, OSError, ValueError):
        return ""
    for entry in document.get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return str(entry.get("hash_string", ""))
    return ""


# ------------------------------------------------------------------------- writer


@dataclass
class TopicInfo:
    name: str
    type: str
    qos: list  # QoS dicts
    type_hash: str = ""
    channel_id: int = 0
    count: int = 0


def header_stamp_ns(data: bytes) -> Optional[int]:
    """builtin_interfaces/Time at the start of a CDR message (std_msgs/Header first), in ns."""
    if len(data) < 12:
        return None
    endian = "<" if data[1] & 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 10**9 + nsec


class BagWriter:
    """Writes one rosbag2 bag directory. Single-threaded: call from one thread only."""

    def __init__(self, directory, chunk_size: int = 1 << 20, compression: str = "zstd",
                 flush_interval_s: float = 1.0, library: str = "nash_cl"):
        from mcap.writer import CompressionType, Writer

        self.directory = Path(directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"output directory {self.directory} exists and is not empty")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.directory.resolve().name}_0.mcap"
        self.path = self.directory / self.file_name
        self._file = open(self.path, "wb")
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE, "": CompressionType.NONE}
        if compression not in kinds:
            raise BagError(f"compression must be one of zstd, lz4, none; got {compression!r}")
        self._writer = Writer(self._file, chunk_size=int(chunk_size), compression=kinds[compression])
        self._writer.start(profile="ros2", library=library)
        self.flush_interval_s = float(flush_interval_s)
        self._last_flush = time.monotonic()
        self.topics: dict[str, TopicInfo] = {}
        self._schemas: dict[str, int] = {}
        self.first_ns: Optional[int] = None
        self.last_ns: Optional[int] = None
        self.message_count = 0
        self.bytes_written = 0
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos: list, definition: Optional[str] = None) -> TopicInfo:
        if type_name not in self._schemas:
            text = definition if definition is not None else message_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(type_name, "ros2msg", text.encode())
        info = TopicInfo(name, type_name, qos, type_hash(type_name))
        info.channel_id = self._writer.register_channel(
            name, "cdr", self._schemas[type_name],
            {"offered_qos_profiles": qos_yaml(qos), "topic_type_hash": info.type_hash},
        )
        self.topics[name] = info
        return info

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None) -> None:
        info = self.topics[topic]
        self._writer.add_message(info.channel_id, log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns, info.count)
        info.count += 1
        self.message_count += 1
        self.bytes_written += len(data)
        if self.first_ns is None or log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        if self.last_ns is None or log_time_ns > self.last_ns:
            self.last_ns = log_time_ns

    def add_metadata(self, name: str, data: dict) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def maybe_flush(self, now: Optional[float] = None) -> bool:
        """Close the open chunk if flush_interval_s has passed since the last flush."""
        now = time.monotonic() if now is None else now
        if now - self._last_flush < self.flush_interval_s:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        self._writer.flush()
        self._last_flush = time.monotonic()

    def metadata(self, custom_data: Optional[dict] = None) -> dict:
        start = self.first_ns or 0
        duration = (self.last_ns - self.first_ns) if self.first_ns is not None else 0
        return {"rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {
                    "name": t.name, "type": t.type, "serialization_format": "cdr",
                    # Version 9 stores the QoS as a YAML sequence (older versions: a string).
                    "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash},
                 "message_count": t.count}
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": self.message_count}],
            "custom_data": {str(k): str(v) for k, v in (custom_data or {}).items()},
            "ros_distro": "jazzy",
        }}

    def close(self, custom_data: Optional[dict] = None) -> dict:
        """Write the summary, footer and metadata.yaml; returns the metadata dict."""
        if self.closed:
            return self.metadata(custom_data)
        meta = self.metadata(custom_data)
        text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=False)
        # rosbag2's MCAP storage keeps its metadata in the file too, so the .mcap alone is a bag.
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text, "ROS_DISTRO": "jazzy"})
        self._writer.finish()
        self._file.close()
        (self.directory / METADATA_FILE).write_text(text)
        self.closed = True
        return meta


def write_metadata_yaml(directory, meta: dict) -> None:
    (Path(directory) / METADATA_FILE).write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=False))


# ------------------------------------------------------------------------- reader


@dataclass
class RawMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    channel_id: int
    sequence: int = 0


@dataclass
class ReadResult:
    """What a read got: everything is valid up to ``end_offset``; ``warning`` says why it stopped early."""

    messages: int = 0
    warning: Optional[str] = None
    complete: bool = False
    end_offset: int = 0
    counts: dict = field(default_factory=dict)


def find_mcap(path) -> Path:
    """The .mcap file of a bag directory (or the file itself)."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(f"no recording at {path}")
    meta = path / METADATA_FILE
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            for rel in info.get("relative_file_paths", []):
                if (path / rel).is_file():
                    return path / rel
        except (yaml.YAMLError, KeyError, TypeError):
            pass
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{path} holds no .mcap file")
    return files[0]


class BagReader:
    """Reads a bag record by record and survives truncation: it stops at the first incomplete
    or corrupt record, keeping everything before it, and says so in ``result.warning``."""

    def __init__(self, path):
        from mcap import records

        self._records = records
        self.path = find_mcap(path)
        self.directory = self.path.parent
        self.schemas: dict = {}  # id -> mcap Schema
        self.channels: dict = {}  # id -> mcap Channel
        self.metadata: dict = {}  # name -> dict
        self.header = None
        self.result = ReadResult()
        self.bag_metadata = self._read_metadata_yaml()
        with open(self.path, "rb") as handle:
            magic = handle.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise NotMcapError(f"{self.path} is not an MCAP file (it does not start with the MCAP magic bytes)")

    def _read_metadata_yaml(self) -> Optional[dict]:
        meta = self.directory / METADATA_FILE
        if not meta.is_file():
            return None
        try:
            return yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        except (yaml.YAMLError, KeyError, TypeError):
            return None

    def topic_types(self) -> dict:
        return {c.topic: self.schemas[c.schema_id].name if c.schema_id in self.schemas else "" for c in self.channels.values()}

    def _records_iter(self, handle) -> Iterator:
        """Top-level records as (opcode, body bytes); stops at the first incomplete one."""
        from mcap.opcode import Opcode

        handle.seek(len(MCAP_MAGIC))
        offset = len(MCAP_MAGIC)
        while True:
            head = handle.read(9)
            if not head:
                self.result.warning = (f"{self.path.name} ends at byte {offset} without a footer (recording not "
                                       f"finalised); read the {self.result.messages} messages before it")
                return
            if len(head) < 9:
                self.result.warning = self._truncated(offset, "record header")
                return
            opcode, length = struct.unpack("<BQ", head)
            if length > 1 << 32:
                self.result.warning = f"{self.path.name}: corrupt record at byte {offset} (length {length}); read stopped there"
                return
            body = handle.read(length)
            if len(body) < length:
                name = Opcode(opcode).name if opcode in Opcode._value2member_map_ else f"opcode {opcode}"
                self.result.warning = self._truncated(offset, f"{name} record")
                return
            offset += 9 + length
            self.result.end_offset = offset
            yield opcode, body
            if opcode == Opcode.FOOTER:
                self.result.complete = True
                return

    def _truncated(self, offset: int, what: str) -> str:
        return (f"{self.path.name} is cut off inside a {what} at byte {offset} (recording not finalised); "
                f"read the {self.result.messages} messages before it")

    def messages(self, topics=None) -> Iterator[RawMessage]:
        """Every message in file order (= receive order for our recorder)."""
        from mcap.data_stream import ReadDataStream
        from mcap.opcode import Opcode
        from mcap.stream_reader import breakup_chunk

        r = self._records
        wanted = None if topics is None else set(topics)
        self.result = ReadResult()
        with open(self.path, "rb") as handle:
            for opcode, body in self._records_iter(handle):
                stream = ReadDataStream(io.BytesIO(body))
                try:
                    if opcode == Opcode.CHUNK:
                        inner = breakup_chunk(r.Chunk.read(stream), validate_crc=True)
                    elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA, Opcode.HEADER):
                        inner = [self._read_one(opcode, stream, len(body))]
                    elif opcode == Opcode.DATA_END:
                        # The summary that follows repeats what was read; the file is complete
                        # as far as messages go even if the summary were damaged.
                        self.result.complete = True
                        return
                    else:
                        continue
                except Exception as exc:  # corrupt record: keep what came before
                    self.result.warning = (f"{self.path.name}: corrupt {Opcode(opcode).name} record before byte "
                                           f"{self.result.end_offset} ({exc}); read the {self.result.messages} messages before it")
                    return
                for record in inner:
                    if isinstance(record, r.Schema):
                        self.schemas[record.id] = record
                    elif isinstance(record, r.Channel):
                        self.channels[record.id] = record
                    elif isinstance(record, r.Metadata):
                        self.metadata[record.name] = dict(record.metadata)
                    elif isinstance(record, r.Header):
                        self.header = record
                    elif isinstance(record, r.Message):
                        channel = self.channels.get(record.channel_id)
                        if channel is None:
                            continue
                        self.result.messages += 1
                        self.result.counts[channel.topic] = self.result.counts.get(channel.topic, 0) + 1
                        if wanted is not None and channel.topic not in wanted:
                            continue
                        schema = self.schemas.get(channel.schema_id)
                        yield RawMessage(channel.topic, schema.name if schema else "", record.log_time,
                                         record.publish_time, record.data, record.channel_id, record.sequence)

    def _read_one(self, opcode, stream, length):
        from mcap.opcode import Opcode

        r = self._records
        if opcode == Opcode.MESSAGE:
            return r.Message.read(stream, length)
        return {Opcode.SCHEMA: r.Schema, Opcode.CHANNEL: r.Channel, Opcode.METADATA: r.Metadata,
                Opcode.HEADER: r.Header}[opcode].read(stream)

    def scan(self) -> ReadResult:
        """Read the whole file once (schemas, channels, metadata, counts); returns the result."""
        for _ in self.messages():
            pass
        return self.result


class Decoder:
    """CDR -> Python objects through mcap_ros2, from the schemas in the recording itself."""

    def __init__(self, reader: BagReader):
        from mcap_ros2.decoder import DecoderFactory

        self._factory = DecoderFactory()
        self._reader = reader
        self._by_channel: dict = {}

    def decode(self, message: RawMessage):
        decoder = self._by_channel.get(message.channel_id)
        if decoder is None:
            channel = self._reader.channels[message.channel_id]
            decoder = self._factory.decoder_for(channel.message_encoding, self._reader.schemas.get(channel.schema_id))
            if decoder is None:
                raise BagError(f"cannot decode topic {message.topic}: no ros2msg schema for {message.type}")
            self._by_channel[message.channel_id] = decoder
        return decoder(message.data)

