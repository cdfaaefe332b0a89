"""The robot bridge's logic, apart from the node: field paths, configuration, control mixing.

A robot speaks standard messages (geometry_msgs ``PoseStamped``, ``Twist``, ...); the game
graph speaks ``nash_cl_msgs/State`` and ``Control``. The bridge maps

* a robot state message -> the state vector x = [msg.<state_fields[0]>, msg.<state_fields[1]>, ...]
* the players' controls -> one command vector u = [u_1; u_2; ...; u_N] (u_1 first, each of
  length m_i) -> msg.<command_fields[j]> = u[j] of one command message.

Field paths are dotted attribute paths, checked against the message type at start. For a
*stamped* type (exactly a ``header`` and one other field, e.g. ``PoseStamped`` = header + pose)
a path may also be given relative to that other field: ``position.x`` means ``pose.position.x``.
On a ``geometry_msgs/Quaternion`` field a state path may end in ``roll``, ``pitch`` or ``yaw``
(e.g. ``orientation.yaw``): the Euler angle (ZYX convention) computed from the quaternion.
An array field takes an index: ``data[0]`` (``std_msgs/Float64MultiArray``: commands are written
into ``data``, as a ros2_control ``JointGroupEffortController`` takes them), or, on a message with
a ``name`` array such as ``sensor_msgs/JointState``, a name: ``position[shoulder]``,
``velocity[elbow]`` is the entry of ``position`` / ``velocity`` at that joint's place in ``name``,
looked up in every message (robots order their joints as they like).

Nothing here creates a node or touches DDS; ``ControlMixer`` takes times as plain seconds.
"""
from __future__ import annotations

import importlib
import math
import re
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..core.config.schema import RUN
from ..core.config.values import (
    MAX_INPUT_DIM, MAX_PLAYERS, bounds_problem, read_choice, read_integer, read_integers, read_number, read_text,
)
from ..core.errors import ConfigError

__all__ = [
    "BridgeConfig", "ControlMixer", "FieldMap", "MixerStatus", "message_type", "message_type_name",
]

NUMERIC_TYPES = frozenset({
    "double", "float", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "octet", "byte", "char", "boolean",
})
FLOAT_TYPES = frozenset({"double", "float"})
EULER_ANGLES = ("roll", "pitch", "yaw")
RELIABILITIES = ("best_effort", "reliable")
STATE_TIMES = ("receipt", "header")
_INDEXED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[([^\[\]]+)\]$")
_FLOAT_SEQUENCES = ("sequence<double>", "sequence<float>")


class MissingEntry(ValueError):
    """A message lacks a named entry (a joint not in its ``name`` array) or an index."""


def _compile_indexed(cls, path: str, writable: bool):
    """("indexed", field, key) for ``field[key]``: key an int index, or a name looked up in ``name``."""
    match = _INDEXED.match(path)
    field, key = match.group(1), match.group(2).strip()
    fields = cls.get_fields_and_field_types()
    if field not in fields:
        raise ValueError(f"{message_type_name(cls)} has no field {field!r} (its fields: {', '.join(fields)})")
    kind = fields[field]
    if not (kind in _FLOAT_SEQUENCES or re.fullmatch(r"(double|float)\[\d+\]", kind)):
        raise ValueError(f"{field!r} is a {kind}, not an array of numbers")
    if re.fullmatch(r"\d+", key):
        return ("indexed", field, int(key))
    if writable:
        raise ValueError(f"command arrays take an index (e.g. {field}[0]), not a name")
    if fields.get("name") != "sequence<string>":
        raise ValueError(f"{message_type_name(cls)} has no name array to look {key!r} up in; use an index, e.g. {field}[0]")
    return ("indexed", field, key)


def message_type(name: str, parameter: str):
    """The message class for ``pkg/msg/Name`` (also accepted: ``pkg/Name``, and a bare
    ``Name`` meaning ``geometry_msgs/msg/Name``)."""
    parts = str(name).strip().split("/")
    if len(parts) == 1:
        parts = ["geometry_msgs", "msg", parts[0]]
    elif len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ConfigError(parameter, f"must be a message type like geometry_msgs/msg/Twist, got {name!r}")
    try:
        cls = getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ConfigError(parameter, f"unknown message type {name!r} (is its package installed and sourced?)") from None
    if not hasattr(cls, "get_fields_and_field_types"):
        raise ConfigError(parameter, f"{name!r} is not a message type")
    return cls


def message_type_name(cls) -> str:
    """``pkg/msg/Name`` of a message class."""
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _nested_type(type_string: str):
    """The class of a nested message field type such as ``geometry_msgs/Point``, else None."""
    if "/" not in type_string or "<" in type_string or "[" in type_string:
        return None
    pkg, name = type_string.split("/")[0], type_string.split("/")[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _stamped_inner(cls) -> Optional[str]:
    """For a stamped type (``header`` plus exactly one other message field) that field's name."""
    fields = cls.get_fields_and_field_types()
    if len(fields) != 2 or fields.get("header") != "std_msgs/Header":
        return None
    (inner,) = [f for f in fields if f != "header"]
    return inner if _nested_type(fields[inner]) is not None else None


def _compile(cls, path: str, writable: bool) -> tuple[tuple[str, ...], Optional[str]]:
    """Attribute chain and Euler angle (or None) of ``path`` on ``cls``; ValueError if invalid."""
    attrs = tuple(path.split("."))
    if not path or not all(attrs):
        raise ValueError("is not a dotted field path")
    current = cls
    for depth, attr in enumerate(attrs):
        fields = current.get_fields_and_field_types()
        last = depth == len(attrs) - 1
        if (last and not writable and attr in EULER_ANGLES
                and message_type_name(current) == "geometry_msgs/msg/Quaternion"):
            return attrs[:-1], attr
        if attr not in fields:
            raise ValueError(f"{message_type_name(current)} has no field {attr!r} "
                             f"(its fields: {', '.join(fields)})")
        nested = _nested_type(fields[attr])
        if last:
            if nested is not None or fields[attr] not in NUMERIC_TYPES:
                hint = f", e.g. {path}.{next(iter(nested.get_fields_and_field_types()))}" if nested else ""
                raise ValueError(f"is a {fields[attr]}, not a number{hint}")
            if writable and fields[attr] not in FLOAT_TYPES:
                raise ValueError(f"is a {fields[attr]}; command fields must be float or double")
            return attrs, None
        if nested is None:
            raise ValueError(f"{'.'.join(attrs[:depth + 1])!r} is a {fields[attr]}, it has no fields")
        current = nested
    raise AssertionError("unreachable")


def _euler(q, angle: str) -> float:
    """Roll, pitch or yaw (ZYX convention) of the quaternion q (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    if angle == "roll":
        return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    if angle == "pitch":
        return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class FieldMap:
    """A list of field paths on one message type, compiled and checked once.

    ``read(msg)`` gives the vector [msg.<path_0>, msg.<path_1>, ...]; ``write(msg, values)``
    sets those fields (float fields only, no Euler angles).
    """

    def __init__(self, cls, paths: Sequence[str], parameter: str, writable: bool = False):
        self.cls = cls
        self.paths = tuple(str(p).strip() for p in paths)
        if not self.paths:
            raise ConfigError(parameter, "must name at least one field")
        inner = _stamped_inner(cls)
        self._compiled = []
        for path in self.paths:
            if _INDEXED.match(path):
                try:
                    self._compiled.append(_compile_indexed(cls, path, writable))
                except ValueError as error:
                    raise ConfigError(parameter, f"bad field {path!r} for {message_type_name(cls)}: {error}") from None
                continue
            try:
                compiled = _compile(cls, path, writable)
            except ValueError as full_error:
                if inner is None or path.split(".")[0] in cls.get_fields_and_field_types():
                    raise ConfigError(parameter, f"bad field {path!r} for {message_type_name(cls)}: {full_error}") from None
                try:  # relative to the stamped type's payload, e.g. position.x = pose.position.x
                    compiled = _compile(cls, f"{inner}.{path}", writable)
                except ValueError as error:
                    raise ConfigError(parameter, f"bad field {path!r} for {message_type_name(cls)} "
                                                 f"(also tried {inner}.{path}): {error}") from None
            self._compiled.append(compiled)
        full = [f"{c[1]}[{c[2]}]" if c[0] == "indexed" else ".".join(c[0] + ((c[1],) if c[1] else ()))
                for c in self._compiled]
        self._by_name = any(c[0] == "indexed" and isinstance(c[2], str) for c in self._compiled)
        self._names: Optional[tuple] = None  # the name array the index cache is for
        self._index: dict = {}
        self._length = max((c[2] + 1 for c in self._compiled if c[0] == "indexed" and isinstance(c[2], int)), default=0)
        if writable and len(set(full)) != len(full):
            dup = next(f for f in full if full.count(f) > 1)
            raise ConfigError(parameter, f"field {dup!r} is named twice")
        self.full_paths = tuple(full)

    def __len__(self) -> int:
        return len(self._compiled)

    def read(self, msg) -> np.ndarray:
        """The values; MissingEntry if a named entry or an index is not in this message."""
        values = np.empty(len(self._compiled))
        if self._by_name:
            names = tuple(msg.name)
            if names != self._names:
                self._names, self._index = names, {name: k for k, name in enumerate(names)}
        for j, compiled in enumerate(self._compiled):
            if compiled[0] == "indexed":
                _, field, key = compiled
                array = getattr(msg, field)
                index = self._index.get(key) if isinstance(key, str) else key
                if index is None or index >= len(array):
                    raise MissingEntry(f"{field}[{key}] is not in the message ({len(array)} entries"
                                       + (f", names {list(self._names)})" if isinstance(key, str) else ")"))
                values[j] = float(array[index])
                continue
            attrs, angle = compiled
            value = msg
            for attr in attrs:
                value = getattr(value, attr)
            values[j] = _euler(value, angle) if angle else float(value)
        return values

    def write(self, msg, values: Sequence[float]) -> None:
        arrays = {}
        for compiled, value in zip(self._compiled, values, strict=True):
            if compiled[0] == "indexed":
                arrays.setdefault(compiled[1], [0.0] * self._length)[compiled[2]] = float(value)
        for field, array in arrays.items():
            setattr(msg, field, array)
        for compiled, value in zip(self._compiled, values, strict=True):
            if compiled[0] == "indexed":
                continue
            attrs = compiled[0]
            target = msg
            for attr in attrs[:-1]:
                target = getattr(target, attr)
            setattr(target, attrs[-1], float(value))


def _text(values: dict, name: str) -> str:
    return read_text(values.get(name), name, nonempty=True)


def _number(values: dict, name: str, minimum: float, strict: bool) -> float:
    value = read_number(values.get(name), name)
    if bounds_problem(value, minimum, open_low=strict):
        raise ConfigError(name, f"must be {'>' if strict else '>='} {minimum:g}, got {value!r}")
    return value


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's validated settings (see ``robot_bridge_node`` for each parameter)."""

    state_topic: str
    state_type: type
    state_map: FieldMap
    state_reliability: str
    command_topic: str
    command_type: type
    command_map: FieldMap
    command_frame_id: str
    num_players: int
    input_dims: tuple[int, ...]
    command_rate: float
    control_timeout: float
    command_limit: float
    game_name: str
    state_time: str = "receipt"  # State.time from the bridge's clock at receipt, or the header stamp
    realtime: bool = False  # run.mode: state with the graph's latest-value QoS, commands at their rate
    applied_map: Optional[FieldMap] = None  # State.applied_controls from the robot's sample, else the last command

    @classmethod
    def from_parameters(cls, values: dict) -> "BridgeConfig":
        """Build from parameter values by name; unset ones are None. ``num_players`` and
        ``input_dims`` override ``game.num_players`` and ``game.input_dims``; if
        ``game.state_dim`` is set, ``state_fields`` must have that many entries."""
        num_players = values.get("num_players")
        source = "num_players"
        if num_players is None:
            num_players, source = values.get("game.num_players"), "game.num_players"
        if num_players is None:
            raise ConfigError("num_players", "is not set (set it, or game.num_players in the params file's /** section)")
        num_players = read_integer(num_players, source, 1, MAX_PLAYERS)
        dims = values.get("input_dims")
        source = "input_dims"
        if dims is None:
            dims, source = values.get("game.input_dims"), "game.input_dims"
        if dims is None:
            raise ConfigError("input_dims", "is not set (set it, or game.input_dims in the params file's /** section)")
        try:
            dims = read_integers(dims, source, 1, MAX_INPUT_DIM)
        except ConfigError:
            dims = None
        if dims is None or len(dims) != num_players:
            given = values.get(source)
            raise ConfigError(source, f"must be {num_players} positive integers (one m_i per player), got "
                                      f"{list(given) if isinstance(given, (list, tuple)) else given!r}")

        state_type = message_type(_text(values, "state_type"), "state_type")
        state_map = FieldMap(state_type, values.get("state_fields") or (), "state_fields")
        state_dim = values.get("game.state_dim")
        if state_dim is not None and len(state_map) != state_dim:
            raise ConfigError("state_fields", f"must have game.state_dim = {state_dim} entries, got {len(state_map)}")
        reliability = read_choice(_text(values, "state_reliability"), "state_reliability", RELIABILITIES)
        command_type = message_type(_text(values, "command_type"), "command_type")
        command_map = FieldMap(command_type, values.get("command_fields") or (), "command_fields", writable=True)
        if len(command_map) != sum(dims):
            raise ConfigError("command_fields", f"must have {sum(dims)} entries (sum of input_dims {list(dims)}: "
                                                f"u_1 first), got {len(command_map)}")
        applied = [field for field in values.get("applied_fields") or () if field]
        applied_map = FieldMap(state_type, applied, "applied_fields") if applied else None
        if applied_map is not None and len(applied_map) != sum(dims):
            raise ConfigError("applied_fields", f"must have {sum(dims)} entries (one per command component, u_1 "
                                                f"first) or none, got {len(applied_map)}")
        return cls(
            state_topic=_text(values, "state_topic"),
            state_type=state_type,
            state_map=state_map,
            state_reliability=reliability,
            command_topic=_text(values, "command_topic"),
            command_type=command_type,
            command_map=command_map,
            command_frame_id=str(values.get("command_frame_id") or ""),
            num_players=num_players,
            input_dims=dims,
            command_rate=_number(values, "command_rate", 0.0, strict=False),
            control_timeout=_number(values, "control_timeout", 0.0, strict=True),
            command_limit=_number(values, "command_limit", 0.0, strict=False),
            game_name=str(values.get("game.name") or ""),
            state_time=_state_time(values, state_type),
            realtime=_mode(values) == "realtime",
            applied_map=applied_map,
        )


def _state_time(values: dict, state_type) -> str:
    value = read_choice(values.get("state_time") or "receipt", "state_time", STATE_TIMES)
    if value == "header" and state_type.get_fields_and_field_types().get("header") != "std_msgs/Header":
        raise ConfigError("state_time", f"header: {message_type_name(state_type)} has no header")
    return value


def _mode(values: dict) -> str:
    return RUN["mode"].read(values.get("run.mode") or RUN.default("mode"), "run.mode")


@dataclass(frozen=True)
class MixerStatus:
    """Players (1..N) never heard from, with a control older than the timeout, and those that
    became stale or fresh again since the previous status."""

    missing: tuple[int, ...]
    stale: tuple[int, ...]
    newly_stale: tuple[int, ...]
    newly_fresh: tuple[int, ...]


class ControlMixer:
    """The latest control of each player, combined into one command vector.

    u = [u_1; ...; u_N] with player i's block zero while it is missing (never heard from) or
    stale (its latest control older than ``timeout`` seconds), so that a player that stops
    talking stops moving the robot; with every player silent the command is zero. Components
    are clipped to [-limit, limit] if ``limit`` > 0.
    """

    def __init__(self, input_dims: Sequence[int], timeout: float, limit: float = 0.0):
        self.input_dims = tuple(int(m) for m in input_dims)
        self.timeout = float(timeout)
        self.limit = float(limit)
        n = len(self.input_dims)
        self.offsets = np.concatenate([[0], np.cumsum(self.input_dims)]).astype(int)
        self.latest: list[Optional[np.ndarray]] = [None] * n
        self.steps: list[Optional[int]] = [None] * n
        self.received_at: list[Optional[float]] = [None] * n
        self.received = [0] * n  # controls accepted, per player
        self.stale_events = [0] * n  # times a player went from fresh to stale
        self.rejected = 0  # controls refused (unknown player, wrong length, non-finite)
        self._stale: set[int] = set()
        self._emitted_step: Optional[int] = None

    @property
    def num_players(self) -> int:
        return len(self.input_dims)

    @property
    def missing(self) -> tuple[int, ...]:
        """Players never heard from."""
        return tuple(i + 1 for i, t in enumerate(self.received_at) if t is None)

    def offer(self, player: int, step: int, u: Sequence[float], now: float) -> Optional[str]:
        """Take player ``player``'s control ``u`` of step ``step`` received at ``now`` (s).
        Returns None if accepted, else why it was refused."""
        if not 1 <= player <= self.num_players:
            self.rejected += 1
            return f"control from unknown player {player} (players are 1..{self.num_players})"
        u = np.asarray(u, dtype=float)
        m = self.input_dims[player - 1]
        if u.shape != (m,):
            self.rejected += 1
            return f"control of player {player} has {u.size} components, expected m_{player} = {m}"
        if not np.all(np.isfinite(u)):
            self.rejected += 1
            return f"control of player {player} at step {step} is not finite: {u.tolist()}"
        i = player - 1
        self.latest[i], self.steps[i], self.received_at[i] = u.copy(), int(step), float(now)
        self.received[i] += 1
        return None

    def status(self, now: float) -> MixerStatus:
        """Classify the players at time ``now`` and record fresh/stale transitions."""
        missing = self.missing
        stale = {i + 1 for i, t in enumerate(self.received_at) if t is not None and now - t > self.timeout}
        newly_stale = tuple(sorted(stale - self._stale))
        newly_fresh = tuple(sorted(self._stale - stale))
        for p in newly_stale:
            self.stale_events[p - 1] += 1
        self._stale = stale
        return MixerStatus(missing, tuple(sorted(stale)), newly_stale, newly_fresh)

    def command(self, now: float, timeout: bool = True) -> tuple[np.ndarray, MixerStatus]:
        """The command vector at ``now`` and the players' status. ``timeout`` False (a lockstep
        step, every player's control of it in hand): no block is zeroed for its age, so what a
        step commands never depends on how long its controls took to come."""
        status = self.status(now)
        u = np.zeros(self.offsets[-1])
        for i, latest in enumerate(self.latest):
            if latest is not None and (not timeout or (i + 1) not in status.stale):
                u[self.offsets[i]:self.offsets[i + 1]] = latest
        if self.limit > 0:
            np.clip(u, -self.limit, self.limit, out=u)
        return u, status

    def take_complete_step(self, every_player: bool = True) -> Optional[int]:
        """Step k if every player's latest control is of step k and k was not taken before.
        ``every_player`` False (a robot in real time): a player never heard from does not hold
        the command back (its block is zero meanwhile), so the arm is driven from the first
        player's first control, not left free until the last one has started."""
        steps = set(self.steps if every_player else (s for s in self.steps if s is not None))
        if len(steps) != 1 or None in steps:
            return None
        (k,) = steps
        if k == self._emitted_step:
            return None
        self._emitted_step = k
        return k
