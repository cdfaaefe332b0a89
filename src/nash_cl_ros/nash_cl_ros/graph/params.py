"""ROS parameters of the graph's nodes, declared from the schema (core/config/schema.py) and
read back for core/config/sections.py.

Every setting is a declared ROS parameter, loaded by ROS from the same params file as
``python -m nash_cl_ros simulate`` (``--ros-args --params-file CONFIG``): the ``/**``
section gives ``game.*`` and ``run.*`` to every node, ``/**/player_i`` gives ``learner.*``
to player i only. The values are validated once, by ``GameConfig.from_sections`` with the
schema's readers, so a node and ``simulate`` accept and refuse exactly the same files.

Why the overrides are validated before they are declared: a params file may say ``eta_c1: 1``
or ``Q: [2, 0, 0, 2]`` (YAML integers) where the schema says double; declaring the override
as-is would fail with an rclpy type error that does not read like a config error. So the
overrides are read, checked by the schema (which names the parameter), and only then declared
with the schema's type and ``ignore_override=True``.
"""
from __future__ import annotations

import math
from typing import Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..core.config.params_file import list_problem
from ..core.config.schema import (
    EXCITATION, EXTRAPOLATION, GAME, GAME_PLAYER, IDENTIFIER, LEARNER, PROBING, REQUIRED, RUN, Key,
)
from ..core.config.sections import GameConfig
from ..core.errors import ConfigError

_TYPES = {
    "number": ParameterType.PARAMETER_DOUBLE,
    "numbers": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "integer": ParameterType.PARAMETER_INTEGER,
    "integers": ParameterType.PARAMETER_INTEGER_ARRAY,
    "text": ParameterType.PARAMETER_STRING,
    "choice": ParameterType.PARAMETER_STRING,
    "flag": ParameterType.PARAMETER_BOOL,
}
# The gains a running player accepts through set_parameters (validated as a whole).
RUNTIME_GAINS = tuple(key.name for key in LEARNER.keys if key.live)


def _schema_keys(group: str, num_players: int = 0) -> list[tuple[str, Key]]:
    """(full parameter name, key) of every schema key under ``group`` (game, run or learner)."""
    sections = {
        "game": [(GAME, "game")] + [(GAME_PLAYER, f"game.player_{j}") for j in range(1, num_players + 1)],
        "run": [(RUN, "run")],
        "learner": [(LEARNER, "learner"), (EXTRAPOLATION, "learner.extrapolation"), (PROBING, "learner.probing"),
                    (IDENTIFIER, "learner.identifier"), (EXCITATION, "learner.identifier.excitation")],
    }[group]
    return [(f"{prefix}.{key.name}", key) for section, prefix in sections for key in section.keys]


def _ros_value(key: Key, value):
    """A value the schema has accepted, as the ROS type of its key."""
    if key.kind == "number":
        return float(value)
    if key.kind == "numbers":
        return [float(v) for v in key.read(value, key.name)]
    if key.kind == "integer":
        return int(value)
    if key.kind == "integers":
        return [int(v) for v in key.read(value, key.name)]
    return value


def _descriptor(key: Key, full_name: str) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=full_name, type=_TYPES[key.kind], description=key.meaning, read_only=not key.live,
    )
    low = -math.inf if key.low is None else key.low
    high = math.inf if key.high is None else key.high
    if key.kind == "number" and (key.low is not None or key.high is not None):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif key.kind == "integer" and key.low is not None:
        high = 2 ** 63 - 1 if key.high is None else int(key.high)
        descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=high, step=0)]
    return descriptor


def _nest(tree: dict, dotted: str, value) -> None:
    *parents, leaf = dotted.split(".")
    for key in parents:
        tree = tree.setdefault(key, {})
    tree[leaf] = value


def _collect_group(group: str, num_players: int, overrides: dict, tree: dict, pending: list, extra_prefix: bool = False) -> None:
    """Values of ``group.*`` (override, else the schema's default) into ``tree``, and their keys
    into ``pending`` (declared once the whole configuration is valid)."""
    keys = _schema_keys(group, num_players)
    for full, key in keys:
        if full in overrides:
            value = overrides[full].value
        elif key.default not in (REQUIRED, None, ()):
            value = key.default
        else:
            continue  # optional and absent (e.g. game.A for a non-linear model)
        pending.append((full, key, value))
        _nest(tree, full, value)
    if extra_prefix:
        # A user model (module.path:factory) may take parameters of its own under game.*.
        known = {full for full, _ in keys}
        for full, parameter in overrides.items():
            if full.startswith(group + ".") and full not in known:
                pending.append((full, None, parameter.value))
                _nest(tree, full, parameter.value)


def _declare(node, pending) -> None:
    from rclpy.exceptions import InvalidParameterValueException

    for name, key, value in pending:
        if key is None:
            descriptor = ParameterDescriptor(name=name, description="Model parameter.", read_only=True, dynamic_typing=True)
        else:
            descriptor, value = _descriptor(key, name), _ros_value(key, value)
        try:
            node.declare_parameter(name, value, descriptor, ignore_override=True)
        except InvalidParameterValueException as exc:  # a range: the schema checks first, this is the backstop
            raise ConfigError(name, str(exc)) from None


def _overrides(node) -> dict:
    # rclpy keeps the params-file and -p values for this node here; there is no public getter.
    return dict(node._parameter_overrides)


def _num_players(overrides: dict) -> int:
    if "game.num_players" in overrides:
        return GAME["num_players"].read(overrides["game.num_players"].value, "game.num_players")
    if "game.input_dims" in overrides:
        return len(GAME["input_dims"].read(overrides["game.input_dims"].value, "game.input_dims"))
    raise ConfigError("game.input_dims", "is required (is the params file given with --ros-args --params-file?)")


def _name_the_node(function):
    """A ConfigError raised while a node is being built carries the node's logger name
    (``nash_cl.player_1``): graph.process has no node then, but its one-line message names it."""
    import functools

    @functools.wraps(function)
    def wrapper(node, *args, **kwargs):
        try:
            return function(node, *args, **kwargs)
        except ConfigError as exc:
            if getattr(exc, "logger_name", None) is None:
                exc.logger_name = node.get_logger().name
            raise

    return wrapper


@_name_the_node
def declare_game_config(node, player: Optional[int] = None) -> GameConfig:
    """Declare ``game.*``, ``run.*`` (and ``learner.*`` for ``player``, 0-based) on ``node``
    and parse them with core/config/sections.py. Raises ConfigError naming the bad parameter."""
    overrides = _overrides(node)
    shared: dict = {}
    declarations: list = []
    _collect_group("game", _num_players(overrides), overrides, shared, declarations, extra_prefix=True)
    _collect_group("run", 0, overrides, shared, declarations)
    nodes: dict = {}
    if player is not None:
        section = f"player_{player + 1}"
        if not any(name.startswith("learner.") for name in overrides):
            raise ConfigError(
                f"{section}.learner",
                f"no learner.* parameters reached node {node.get_fully_qualified_name()}; the params file "
                f"needs a section /**/{section} (matches in any namespace)",
            )
        learner: dict = {}
        _collect_group("learner", 0, overrides, learner, declarations)
        nodes = {section: learner}
    # Validate everything first (config.py names the parameter), then declare: a node
    # never ends up with half of a bad configuration declared.
    config = GameConfig.from_sections(shared, nodes, source=None, players_required=[] if player is None else [player])
    config.game.build()  # the model, Q >= 0, R_ii > 0 and the like
    if player is not None and config.game.num_players <= player:
        raise ConfigError("player_index", f"must be 1..{config.game.num_players}, got {player + 1}")
    _declare(node, declarations)
    return config


def declare_peer_wait(node) -> tuple[float, float]:
    """``peer_timeout`` (seconds a node waits for its peers at start-up; 0: for ever) and
    ``peer_report_period`` (how long before it says what it waits for, and how often)."""
    from .run_options import DEFAULT_PEER_TIMEOUT_S

    timeout = declare_node_parameter(
        node, "peer_timeout", DEFAULT_PEER_TIMEOUT_S,
        "Seconds to wait at start-up for the game's other nodes before giving up with exit code 3 (0: for ever).",
        0.0, 1e9)
    report = declare_node_parameter(
        node, "peer_report_period", 5.0,
        "Seconds of waiting for the game's other nodes after which, and then as often, a node says what it waits for.",
        0.1, 3600.0)
    return timeout, report


def warn_unused_overrides(node) -> None:
    """Call at the end of a node's __init__: names a params-file key no one declared (a typo)."""
    for name in sorted(set(_overrides(node)) - set(node._parameters)):
        node.get_logger().warning(f"parameter {name!r} from the params file is not used by this node")


@_name_the_node
def declare_node_parameter(node, name: str, default, description: str, low=None, high=None, read_only=True,
                           dynamic_typing=False):
    """A node-specific parameter (player_index, expected_subscribers, ...) with a descriptor.

    A bool, int, float or str ``default`` fixes the type (an override is read as that kind of
    the schema); any other default (a list, a ``Parameter.Type`` for "unset", None) and
    ``dynamic_typing`` (a float that takes integers too) leave the type to rclpy, whose refusal
    becomes a ConfigError naming the parameter."""
    kind = {bool: "flag", int: "integer", float: "number", str: "text"}.get(type(default))
    if kind is None or dynamic_typing:
        from rclpy.exceptions import InvalidParameterTypeException

        descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=dynamic_typing)
        try:
            return node.declare_parameter(name, default, descriptor).value
        except InvalidParameterTypeException as exc:
            raise ConfigError(name, f"has the wrong type ({str(exc).split(':')[0]})") from None
    key = Key(name, kind, description, default, low, high, live=not read_only)
    overrides = _overrides(node)
    value = key.read(overrides[name].value, name) if name in overrides else default
    node.declare_parameter(name, _ros_value(key, value), _descriptor(key, name), ignore_override=True)
    return value


def _params_file_problem(args) -> Optional[str]:
    """What rcl's params-file parser would refuse with its own error log (and a traceback
    from rclpy.init) that can be named here first, with how to write it: a list holding lists
    or mappings, a list mixing integers and decimals (core.config.params_file.list_problem).
    None if nothing is found (rcl still has the last word)."""
    import yaml

    paths = [args[i + 1] for i, arg in enumerate(args[:-1]) if arg == "--params-file"]
    for path in paths:
        try:
            with open(path) as handle:
                document = yaml.safe_load(handle)
        except (OSError, yaml.YAMLError):
            continue  # rcl reports it
        found = list_problem(document)
        if found:
            return f"{path}: {found}"
    return None
