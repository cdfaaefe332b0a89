"""bench messages: the Python-side cost of one message of each hot topic (State, Control,
ActorWeights, ActorWeightsBundle at the default sizes n = 2, N = 2, m_i = 1, p = 3).

(a) filling a reused message (as the nodes do) against building a new one;
(b) rclpy.serialization.serialize_message / deserialize_message beside the hand-written CDR
    of the raw path, and publish(msg) against publish(bytes) to a topic without subscribers;
(c) publish -> take through Fast DDS between this process and an echo process, typed
    (``publish(msg)``, a normal subscription) against raw (``publish(bytes)``,
    ``create_subscription(..., raw=True)``): "raw" packs and unpacks the CDR in Python
    (``CDR`` below), since a node needs the decoded fields for its input checks; "raw, bare"
    sends fixed bytes and decodes nothing (the floor of the raw path). Round trip / 2, and
    the cost of one publish (fill or pack included) and of one take (field decoding included);
(d) conversions on receipt: np.array / np.asarray / np.frombuffer of the array field, and
    the finite check (checks.finite against math.isfinite element by element).

Every figure is the median over interleaved repetitions; ratios are taken within a
repetition, then their median. Absolute times are context only (shared machine; the load
average is printed with them). Numbers, not a test.
"""
from __future__ import annotations

import math
import os
import signal
import struct
import sys
import time

import numpy as np

TYPES = ("State", "Control", "ActorWeights", "ActorWeightsBundle")
FRAME_ID = "two_player"
N_STATE, N_PLAYERS, M_INPUT, P_BASIS = 2, 2, 1, 3
ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian (XCDR1: 8-byte values aligned to 8)

# Field layouts after the 4-byte encapsulation header, in declaration order. ``header``
# is std_msgs/Header: stamp.sec (int32), stamp.nanosec (uint32), frame_id (string).
LAYOUTS = {
    "State": (("header", "header"), ("step", "u64"), ("time", "f64"), ("x", "f64[]"),
              ("applied_controls", "f64[]"), ("rejected_reasons", "str[]"), ("rejected_counts", "u64[]"),
              ("late_samples", "u64"), ("late_by_player", "u64[]")),
    "Control": (("header", "header"), ("player", "u32"), ("step", "u64"), ("u", "f64[]")),
    "ActorWeights": (("header", "header"), ("player", "u32"), ("step", "u64"), ("actor_weights", "f64[]")),
    "ActorWeightsBundle": (("header", "header"), ("step", "u64"), ("num_players", "u32"), ("basis_size", "u32"),
                           ("actor_weights", "f64[]"), ("source_steps", "u64[]"), ("present", "bool[]")),
}
ARRAY_FIELD = {"State": "x", "Control": "u", "ActorWeights": "actor_weights", "ActorWeightsBundle": "actor_weights"}
_SCALAR = {"u32": ("I", 4), "u64": ("Q", 8), "f64": ("d", 8), "i32": ("i", 4)}
_ELEMENT = {"f64[]": ("d", 8), "u64[]": ("Q", 8), "bool[]": ("?", 1)}


def _pad(pos: int, align: int) -> int:
    return (-pos) % align


class CDR:
    """Hand-written CDR encoder/decoder of one message type, for the raw path.

    ``pack(values)``: bytes for ``publish(bytes)``; the struct layout is compiled once per
    combination of string and sequence lengths (fixed in a game) and cached. ``unpack(buf)``:
    a dict of the fields, arrays as read-only numpy views of ``buf`` (``str[]`` fields must be
    empty, else ValueError: a node would fall back to the typed path then)."""

    def __init__(self, name: str):
        self.name = name
        self.layout = LAYOUTS[name]
        self._packers: dict = {}

    def _compile(self, values: dict):
        fmt, pos, order = ["<4s"], 0, []
        for field, kind in self.layout:
            if kind == "header":
                fmt.append("iI")
                pos += 8
                order.append(("sec", None))
                order.append(("nanosec", None))
                kind, field = "str", "frame_id"
            if kind == "str":
                size = len(values[field].encode()) + 1
                fmt.append(f"I{size}s")
                pos += 4 + size
                order.append((field, "str"))
            elif kind in _SCALAR:
                code, size = _SCALAR[kind]
                pad = _pad(pos, size)
                fmt.append("x" * pad + code)
                pos += pad + size
                order.append((field, None))
            elif kind == "str[]":
                if values.get(field):
                    raise ValueError(f"{field}: only empty string sequences are packed")
                pad = _pad(pos, 4)
                fmt.append("x" * pad + "I")
                pos += pad + 4
                order.append((field, "count"))
            else:
                code, size = _ELEMENT[kind]
                count = len(values[field])
                pad = _pad(pos, 4)
                pos += pad + 4
                pad2 = _pad(pos, size) if count else 0
                fmt.append("x" * pad + "I" + "x" * pad2 + f"{count}{code}")
                pos += pad2 + count * size
                order.append((field, "seq"))
        return struct.Struct("".join(fmt)), tuple(order)

    def key(self, values: dict) -> tuple:
        return tuple(len(values[f]) for f, k in self.layout if k.endswith("[]")) + (values["frame_id"],)

    def pack(self, values: dict) -> bytes:
        key = self.key(values)
        packer = self._packers.get(key)
        if packer is None:
            packer = self._packers[key] = self._compile(values)
        layout, order = packer
        args = [ENCAPSULATION]
        for field, how in order:
            value = values.get(field, ())
            if how is None:
                args.append(value)
            elif how == "str":
                encoded = value.encode()
                args.append(len(encoded) + 1)
                args.append(encoded)
            elif how == "count":
                args.append(len(value))
            else:
                sequence = value.tolist() if isinstance(value, np.ndarray) else value
                args.append(len(sequence))
                args.extend(sequence)
        return layout.pack(*args)

    def unpack(self, buf: bytes) -> dict:
        out = {}
        pos = 4  # absolute offset; alignment is relative to 4 (after the encapsulation)
        unpack_from = struct.unpack_from
        for field, kind in self.layout:
            if kind == "header":
                out["sec"], out["nanosec"], size = unpack_from("<iII", buf, pos)
                out["frame_id"] = buf[pos + 12:pos + 11 + size].decode()
                pos += 12 + size
            elif kind in _SCALAR:
                code, size = _SCALAR[kind]
                pos += _pad(pos - 4, size)
                out[field] = unpack_from("<" + code, buf, pos)[0]
                pos += size
            else:
                pos += _pad(pos - 4, 4)
                (count,) = unpack_from("<I", buf, pos)
                pos += 4
                if kind == "str[]":
                    if count:
                        raise ValueError(f"{field}: {count} strings (decode the typed message instead)")
                    out[field] = ()
                    continue
                code, size = _ELEMENT[kind]
                if count:
                    pos += _pad(pos - 4, size)
                dtype = {"d": "<f8", "Q": "<u8", "?": "?"}[code]
                out[field] = np.frombuffer(buf, dtype, count, pos)
                pos += count * size
        return out


def _loadavg() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} (1/5/15 min), {os.cpu_count()} cores"


def sample_values(name: str, step: int = 7) -> dict:
    """Field values of one message at the default game sizes (numpy where a node has numpy)."""
    values = {"sec": 1765000000, "nanosec": 123456789, "frame_id": FRAME_ID, "step": step}
    if name == "State":
        values.update(time=step * 0.001, x=np.array([1.0, -1.0]), applied_controls=np.array([0.25, -0.5]),
                      rejected_reasons=(), rejected_counts=(), late_samples=0, late_by_player=np.zeros(0, dtype=np.uint64))
    elif name == "Control":
        values.update(player=1, u=np.array([0.125]))
    elif name == "ActorWeights":
        values.update(player=1, actor_weights=np.array([1.0, 0.25, 0.75]))
    else:
        values.update(num_players=N_PLAYERS, basis_size=P_BASIS,
                      actor_weights=np.arange(N_PLAYERS * P_BASIS, dtype=float) / 8.0,
                      source_steps=[step] * N_PLAYERS, present=[True] * N_PLAYERS)
    return values


def message_class(name: str):
    from nash_cl_msgs import msg

    return getattr(msg, name)


# -- (a) filling a message, as the nodes do -----------------------------------------------------------------
def fillers(name: str, clock):
    """(new, reused) functions (values -> message), each as a node would fill its message."""
    from ..graph.messages import doubles, stamp

    cls = message_class(name)
    field = ARRAY_FIELD[name]
    reused = cls()
    reused.header.frame_id = FRAME_ID

    if name == "State":
        def fill(msg, v):
            stamp(msg.header, clock)
            msg.step = v["step"]
            msg.time = v["time"]
            msg.x = doubles(v["x"])
            msg.applied_controls = doubles(v["applied_controls"])
            return msg
    elif name == "ActorWeightsBundle":
        reused.num_players, reused.basis_size = N_PLAYERS, P_BASIS

        def fill(msg, v):
            stamp(msg.header, clock)
            msg.step = v["step"]
            msg.actor_weights = doubles(v["actor_weights"])
            msg.source_steps = [int(s) for s in v["source_steps"]]
            msg.present = list(v["present"])
            return msg
    else:
        reused.player = 1

        def fill(msg, v):
            stamp(msg.header, clock)
            msg.step = v["step"]
            setattr(msg, field, doubles(v[field]))
            return msg

    def new(v):
        msg = cls(num_players=N_PLAYERS, basis_size=P_BASIS) if name == "ActorWeightsBundle" else (
            cls() if name == "State" else cls(player=1))
        msg.header.frame_id = FRAME_ID
        return fill(msg, v)

    return new, (lambda v: fill(reused, v)), reused


def _per_call(fn, arg, loops: int) -> float:
    """Microseconds per call of fn(arg), over ``loops`` calls."""
    started = time.perf_counter()
    for _ in range(loops):
        fn(arg)
    return (time.perf_counter() - started) * 1e6 / loops


def interleaved(variants: dict, arg, loops: int, repeats: int) -> dict:
    """{variant: [µs per call in each repetition]}, the variants alternating in every repetition."""
    times = {key: [] for key in variants}
    for _ in range(repeats):
        for key, fn in variants.items():
            times[key].append(_per_call(fn, arg, loops))
    return times


def median_ratio(times: dict, num: str, den: str) -> float:
    return float(np.median(np.array(times[num]) / np.array(times[den])))


def med(values) -> float:
    return float(np.median(values))


def part_fill(clock, loops: int, repeats: int) -> dict:
    print(f"\n(a) filling a message: a new one per message vs the node's reused one (header stamp, step, arrays via "
          f"messages.doubles); µs per message, median of {repeats} interleaved repetitions of {loops}")
    print(f"{'type':<20} {'new':>8} {'reused':>8} {'reused/new':>11}")
    result = {}
    for name in TYPES:
        new, reused, _ = fillers(name, clock)
        values = sample_values(name)
        times = interleaved({"new": new, "reused": reused}, values, loops, repeats)
        ratio = median_ratio(times, "reused", "new")
        result[name] = {"new": med(times["new"]), "reused": med(times["reused"]), "ratio": ratio}
        print(f"{name:<20} {result[name]['new']:>8.2f} {result[name]['reused']:>8.2f} {ratio:>11.2f}")
    return result


# -- (b) serialisation --------------------------------------------------------------------------------------
def part_serialise(clock, loops: int, repeats: int, node=None) -> dict:
    from rclpy.serialization import deserialize_message, serialize_message

    from ..graph import topics

    print(f"\n(b) rclpy.serialization and the hand-written CDR of the raw path (fields -> bytes, bytes -> fields "
          f"as numpy views); publish to a topic without subscribers (rclpy's conversion and rmw's serialisation, no "
          f"delivery), typed vs bytes; µs per message, median of {repeats} interleaved repetitions of {loops}")
    print(f"{'type':<20} {'bytes':>5} {'serialize':>10} {'deserialize':>12} {'CDR.pack':>9} {'CDR.unpack':>11} "
          f"{'pack/serialize':>15} {'unpack/deserialize':>19} | {'publish(msg)':>12} {'publish(bytes)':>15} "
          f"{'bytes/msg':>10}")
    result = {}
    for name in TYPES:
        cls = message_class(name)
        _, reused, msg = fillers(name, clock)
        values = sample_values(name)
        reused(values)
        data = serialize_message(msg)
        codec = CDR(name)
        codec.pack(values)
        # A publisher nobody subscribes to (this process's own topic): rclpy's conversion and rmw's
        # serialisation into the writer's history, without any delivery.
        lonely = node.create_publisher(cls, f"bench_msg_lonely_{os.getpid()}/{name}", topics.LOCKSTEP_QOS)
        variants = {"serialize": lambda _: serialize_message(msg), "deserialize": lambda _: deserialize_message(data, cls),
                    "pack": lambda _: codec.pack(values), "unpack": lambda _: codec.unpack(data),
                    "publish(msg)": lambda _: lonely.publish(msg), "publish(bytes)": lambda _: lonely.publish(data)}
        times = interleaved(variants, None, loops, repeats)
        row = {k: med(v) for k, v in times.items()}
        row["bytes"] = len(data)
        row["pack/serialize"] = median_ratio(times, "pack", "serialize")
        row["unpack/deserialize"] = median_ratio(times, "unpack", "deserialize")
        row["bytes/msg"] = median_ratio(times, "publish(bytes)", "publish(msg)")
        node.destroy_publisher(lonely)
        result[name] = row
        print(f"{name:<20} {len(data):>5} {row['serialize']:>10.2f} {row['deserialize']:>12.2f} {row['pack']:>9.2f} "
              f"{row['unpack']:>11.2f} {row['pack/serialize']:>15.2f} {row['unpack/deserialize']:>19.2f} | "
              f"{row['publish(msg)']:>12.2f} {row['publish(bytes)']:>15.2f} {row['bytes/msg']:>10.2f}")
    return result


def check_codec(clock) -> None:
    """The hand-written CDR agrees with rclpy's both ways (padding bytes aside)."""
    from rclpy.serialization import deserialize_message, serialize_message

    for name in TYPES:
        cls = message_class(name)
        _, reused, msg = fillers(name, clock)
        values = sample_values(name)
        reused(values)
        values.update(sec=msg.header.stamp.sec, nanosec=msg.header.stamp.nanosec)
        packed = CDR(name).pack(values)
        back = deserialize_message(packed, cls)
        if back != msg:
            raise AssertionError(f"{name}: CDR.pack differs from the typed message:\n{back}\n{msg}")
        decoded = CDR(name).unpack(serialize_message(msg))
        for key, value in values.items():
            if key in decoded and not np.array_equal(np.asarray(decoded[key]), np.asarray(value)):
                raise AssertionError(f"{name}.{key}: CDR.unpack gave {decoded[key]!r}, expected {value!r}")


# -- (c) publish -> take through Fast DDS -------------------------------------------------------------------
MODES = ("typed", "raw", "raw, bare")
_MODE_TAG = {"typed": "typed", "raw": "raw", "raw, bare": "bare"}


def echo_topics(name: str):
    """(mode, ping topic, pong topic) of one type."""
    return [(mode, f"bench_msg/{name}/{_MODE_TAG[mode]}/ping", f"bench_msg/{name}/{_MODE_TAG[mode]}/pong")
            for mode in MODES]


class _Endpoint:
    """This process's side of one (type, mode): publish a ping, the echo's pong comes back."""

    def __init__(self, node, taker, name: str, mode: str, ping: str, pong: str, clock):
        from ..graph import topics

        self.name, self.mode = name, mode
        self.cls = message_class(name)
        self.codec = CDR(name)
        self.values = sample_values(name)
        self.field = ARRAY_FIELD[name]
        self.pub = node.create_publisher(self.cls, ping, topics.LOCKSTEP_QOS)
        self.sink = node.create_publisher(self.cls, ping.replace("/ping", "/sink"), topics.LOCKSTEP_QOS)
        self.got = []
        self.sub = node.create_subscription(self.cls, pong, self.got.append, topics.LOCKSTEP_QOS, raw=mode != "typed")
        # Not in any executor: its history is taken by hand, one message at a time (the take cost).
        self.taker = taker.create_subscription(self.cls, pong, lambda _: None, topics.MONITOR_QOS, raw=mode != "typed")
        _, fill, self.msg = fillers(name, clock)
        self.fill = fill
        self.bare = serialize_message_of(self.msg, fill, self.values)
        self.step = 0
        self.clock = clock

    def send(self, sink: bool = False) -> None:
        """Fill or pack one message of the next step and publish it (the publish cost): on the
        ping topic (echoed) or on the sink (taken by the other process, not answered)."""
        pub = self.sink if sink else self.pub
        self.step += 1
        v = self.values
        v["step"] = self.step
        if self.mode == "typed":
            pub.publish(self.fill(v))
        elif self.mode == "raw":
            v["sec"], v["nanosec"] = divmod(self.clock.now().nanoseconds, 1000000000)
            pub.publish(self.codec.pack(v))
        else:
            pub.publish(self.bare)

    def decode(self, item):
        """What a node reads of a message it took: the step and the array field as numpy."""
        if self.mode == "typed":
            return item.step, np.frombuffer(getattr(item, self.field), dtype=float)
        if self.mode == "raw":
            fields = self.codec.unpack(item)
            return fields["step"], fields[self.field]
        return item

    def take_one(self):
        taken = self.taker.handle.take_message(self.cls, self.taker.raw)
        if taken is None:
            return None
        return self.decode(taken[0])


def serialize_message_of(msg, fill, values):
    from rclpy.serialization import serialize_message

    fill(values)
    return serialize_message(msg)


def part_dds(round_trips: int, burst: int, repeats: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from ..graph.dds import use_graph_profiles
    from ..graph.lifecycle import make_executor
    from ..graph.supervisor import ChildProcess
    from .graph import _domain

    domain = _domain(97)
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    use_graph_profiles(env)
    use_graph_profiles()  # this process too (before its rclpy.init)
    echo = ChildProcess("echo", [sys.executable, "-m", "nash_cl_ros.bench.messages_echo"], env=env)
    context = Context()
    rclpy.init(context=context, domain_id=int(domain))
    executor = None
    try:
        node = Node("bench_messages", context=context)
        taker = Node("bench_messages_taker", context=context)
        executor = make_executor(context)
        kind = type(executor).__name__
        executor.add_node(node)
        ends = {(name, mode): _Endpoint(node, taker, name, mode, ping, pong, node.get_clock())
                for name in TYPES for mode, ping, pong in echo_topics(name)}
        deadline = time.monotonic() + 60
        for end in ends.values():  # until every echo answers
            while not end.got:
                if time.monotonic() > deadline or echo.poll() is not None:
                    raise RuntimeError(f"the echo process never answered on {end.name} ({end.mode})")
                end.send()
                executor.spin_once(timeout_sec=0.05)
        print(f"\n(c) publish -> take through Fast DDS, this process <-> an echo process ({kind}, domain {domain}, "
              f"localhost, the graph's QoS and profiles); µs per message, median of {repeats} interleaved "
              f"repetitions")
        print(f"    one way: round trip / 2; {round_trips} pings per repetition and type, the three modes taking "
              f"turns ping by ping; each sent (fill or pack included), echoed by the other process (typed: taken "
              f"and published again; raw: unpacked and packed again), received and decoded here")
        print(f"    publish: one send (fill or pack included) to a topic the other process takes without answering, "
              f"{round_trips} per repetition, modes taking turns; take: {burst} echoed messages taken one by one from a "
              f"subscription outside the executor, field decoding included")
        rtt = {key: [] for key in ends}
        pub_cost = {key: [] for key in ends}
        take_cost = {key: [] for key in ends}
        for _ in range(repeats):
            for name in TYPES:
                group = [ends[(name, mode)] for mode in MODES]
                samples = {end.mode: [] for end in group}
                publishes = {end.mode: [] for end in group}
                for i in range(round_trips + 5):
                    for end in group:
                        end.got.clear()
                        started = time.perf_counter()
                        end.send()
                        while not end.got:
                            executor.spin_once(timeout_sec=1.0)
                        end.decode(end.got[0])
                        done = time.perf_counter()
                        if i >= 5:
                            samples[end.mode].append(done - started)
                for i in range(round_trips + 5):
                    for end in group:
                        started = time.perf_counter()
                        end.send(sink=True)
                        done = time.perf_counter()
                        if i >= 5:
                            publishes[end.mode].append(done - started)
                    if i % 50 == 49:
                        time.sleep(0.002)  # let the sink keep up (its history is 1000 deep)
                for end in group:
                    rtt[(name, end.mode)].append(1e6 * float(np.median(samples[end.mode])) / 2)
                    pub_cost[(name, end.mode)].append(1e6 * float(np.median(publishes[end.mode])))
            for key, end in ends.items():  # the take cost, from a burst
                while end.taker.handle.take_message(end.cls, end.taker.raw) is not None:
                    pass  # what the round trips left in its history
                end.got.clear()
                for _ in range(burst):
                    end.send()
                # The executor's subscription of the same topic counts the echoes in (both readers
                # are in this participant): once it has them all, so has the taker.
                deadline = time.monotonic() + 5.0
                while len(end.got) < burst and time.monotonic() < deadline:
                    executor.spin_once(timeout_sec=0.05)
                time.sleep(0.01)
                takes = []
                while True:
                    started = time.perf_counter()
                    item = end.take_one()
                    if item is None:
                        break
                    takes.append(time.perf_counter() - started)
                if len(takes) < burst // 2:
                    print(f"  ({end.name}, {end.mode}: only {len(takes)} of {burst} echoed messages to take)",
                          file=sys.stderr)
                if takes:
                    take_cost[key].append(1e6 * float(np.median(takes)))
                end.got.clear()
        executor.spin_once(timeout_sec=0.1)
    finally:
        if executor is not None and hasattr(executor, "shutdown"):
            executor.shutdown()
        rclpy.try_shutdown(context=context)
        echo.stop(timeout=10, first=signal.SIGTERM)

    def ratio(series, name, mode):
        a, b = np.array(series[(name, mode)]), np.array(series[(name, "typed")])
        k = min(len(a), len(b))
        return float(np.median(a[:k] / b[:k])) if k else float("nan")

    print(f"{'type':<20} {'one way typed':>13} {'raw':>7} {'bare':>7} {'raw/typed':>10} {'bare/typed':>11} | "
          f"{'publish typed':>13} {'raw':>6} {'bare':>6} {'raw/typed':>9} | {'take typed':>10} {'raw':>6} "
          f"{'bare':>6} {'raw/typed':>9}")
    result = {}
    for name in TYPES:
        row = {}
        for what, series in (("one_way", rtt), ("publish", pub_cost), ("take", take_cost)):
            for mode in MODES:
                row[f"{what} {mode}"] = med(series[(name, mode)]) if series[(name, mode)] else float("nan")
            row[f"{what} raw/typed"] = ratio(series, name, "raw")
            row[f"{what} bare/typed"] = ratio(series, name, "raw, bare")
        result[name] = row
        print(f"{name:<20} {row['one_way typed']:>13.1f} {row['one_way raw']:>7.1f} {row['one_way raw, bare']:>7.1f} "
              f"{row['one_way raw/typed']:>10.2f} {row['one_way bare/typed']:>11.2f} | "
              f"{row['publish typed']:>13.1f} {row['publish raw']:>6.1f} {row['publish raw, bare']:>6.1f} "
              f"{row['publish raw/typed']:>9.2f} | {row['take typed']:>10.1f} {row['take raw']:>6.1f} "
              f"{row['take raw, bare']:>6.1f} {row['take raw/typed']:>9.2f}")
    return result


# -- (d) conversions on receipt -----------------------------------------------------------------------------
def part_receipt(clock, loops: int, repeats: int) -> dict:
    from ..graph import message_checks as checks

    print(f"\n(d) on receipt, the array field of a taken typed message (an array('d')), µs per message, median of "
          f"{repeats} interleaved repetitions of {loops}")
    print(f"{'type':<20} {'field':<14} {'np.array':>9} {'np.asarray':>11} {'np.frombuffer':>14} "
          f"{'frombuffer/array':>17} | {'checks.finite':>13} {'math.isfinite':>14} {'math/checks':>12}")
    result = {}
    for name in TYPES:
        _, fill, msg = fillers(name, clock)
        fill(sample_values(name))
        field = ARRAY_FIELD[name]
        values = getattr(msg, field)
        shape = (N_PLAYERS, P_BASIS) if name == "ActorWeightsBundle" else (-1,)
        variants = {
            "np.array": lambda v: np.array(v).reshape(shape),
            "np.asarray": lambda v: np.asarray(v).reshape(shape),
            "np.frombuffer": lambda v: np.frombuffer(v, dtype=float).reshape(shape),
            "checks.finite": checks.finite,
            "math.isfinite": lambda v: all(map(math.isfinite, v)),
        }
        times = interleaved(variants, values, loops, repeats)
        row = {k: med(v) for k, v in times.items()}
        row["frombuffer/array"] = median_ratio(times, "np.frombuffer", "np.array")
        row["math/checks"] = median_ratio(times, "math.isfinite", "checks.finite")
        result[name] = row
        print(f"{name:<20} {field + f'[{len(values)}]':<14} {row['np.array']:>9.2f} {row['np.asarray']:>11.2f} "
              f"{row['np.frombuffer']:>14.2f} {row['frombuffer/array']:>17.2f} | {row['checks.finite']:>13.2f} "
              f"{row['math.isfinite']:>14.2f} {row['math/checks']:>12.2f}")
    return result


def run(args) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    quick = getattr(args, "quick", False)
    loops, repeats = (2000, 5) if quick else (20000, 9)
    started = time.perf_counter()
    print(f"# bench messages ({'quick' if quick else 'full'}); {_loadavg()}")
    print(f"default game sizes: n = {N_STATE}, N = {N_PLAYERS}, m_i = {M_INPUT}, p = {P_BASIS}; "
          f"ROS_PYTHON_CHECK_FIELDS={os.environ.get('ROS_PYTHON_CHECK_FIELDS', '(unset: setters do not check)')}")
    context = Context()
    rclpy.init(context=context)
    try:
        node = Node("bench_messages_clock", context=context)
        clock = node.get_clock()
        check_codec(clock)
        fill = part_fill(clock, loops, repeats)
        serial = part_serialise(clock, loops, repeats, node)
        receipt = part_receipt(clock, loops, repeats)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    print(f"  ({_loadavg()})")
    dds = part_dds(round_trips=100 if quick else 300, burst=200 if quick else 500, repeats=3 if quick else 7)
    print(f"\nsummary per type (ratios within this run; {_loadavg()}):")
    for name in TYPES:
        f, s, c, d = fill[name], serial[name], dds[name], receipt[name]
        print(f"{name}: fill reused/new {f['ratio']:.2f}; serialize {s['serialize']:.2f} us, deserialize "
              f"{s['deserialize']:.2f} us; round trip raw/typed {c['one_way raw/typed']:.2f}, bare/typed "
              f"{c['one_way bare/typed']:.2f}; publish raw/typed {c['publish raw/typed']:.2f}; take raw/typed "
              f"{c['take raw/typed']:.2f}; frombuffer/array {d['frombuffer/array']:.2f}")
    print(f"({time.perf_counter() - started:.1f} s)")
    return 0
