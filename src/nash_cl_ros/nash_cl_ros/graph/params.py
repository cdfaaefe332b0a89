"""ROS parameters of the graph's nodes: schema with descriptors, read back for core/config/sections.py.

Every setting is a declared ROS parameter, loaded by ROS from the same params file as
``python -m nash_cl_ros simulate`` (``--ros-args --params-file CONFIG``): the ``/**``
section gives ``game.*`` and ``run.*`` to every node, ``/**/player_i`` gives ``learner.*``
to player i only. The values are validated once, by ``GameConfig.from_sections``, so a
node and ``simulate`` accept and refuse exactly the same files.

Why values are coerced before they are declared: a params file may say ``eta_c1: 1`` or
``Q: [2, 0, 0, 2]`` (YAML integers) where the schema says double; declaring with the
override as-is would fail with an rclpy type error that does not read like a config
error. So the overrides are read, coerced to the schema type, checked by config.py (which
names the parameter), and only then declared with ``ignore_override=True``.
"""
from __future__ import annotations

import math
import os
import re
import sys
import time
from dataclasses import dataclass
from typing import Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..core.config.sections import GameConfig
from ..core.errors import ConfigError

INT_MAX = 2 ** 63 - 1
_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "integer": ParameterType.PARAMETER_INTEGER,
    "integer_array": ParameterType.PARAMETER_INTEGER_ARRAY,
    "string": ParameterType.PARAMETER_STRING,
    "bool": ParameterType.PARAMETER_BOOL,
}
# The gains a running player accepts through set_parameters (validated as a whole).
RUNTIME_GAINS = ("eta_c1", "eta_c2", "eta_a1", "eta_a2", "beta", "nu", "gamma_max")


@dataclass(frozen=True)
class Spec:
    name: str  # relative to the group, e.g. "eta_c1" or "player_1.Q"
    kind: str  # key of _TYPES
    description: str
    default: object = None  # None: declared only if the params file sets it
    low: Optional[float] = None  # inclusive range, where one exists
    high: Optional[float] = None
    read_only: bool = True  # structural: fixed for the life of the node


def _game_specs(num_players: int) -> list[Spec]:
    specs = [
        Spec("name", "string", "Game name (frame_id of every message).", "game"),
        Spec("model", "string", "Plant model: vamvoudakis_lewis_2011, linear or module.path:factory."),
        Spec("num_players", "integer", "Number of players N.", None, 1, 64),
        Spec("state_dim", "integer", "State dimension n.", None, 1, 1000),
        Spec("input_dims", "integer_array", "Input dimension m_i of each player (N values)."),
        Spec("basis_degrees", "integer_array", "Degrees of the polynomial basis sigma.", [2]),
        Spec("A", "double_array", "Model linear: drift matrix A, n x n row-major."),
    ]
    for j in range(1, num_players + 1):
        specs += [
            Spec(f"player_{j}.Q", "double_array", f"State cost Q_{j} (n x n row-major, symmetric positive semi-definite)."),
            Spec(f"player_{j}.R", "double_array", f"Input costs R_{j}1..R_{j}N, each m_k x m_k row-major, concatenated."),
            Spec(f"player_{j}.ideal_weights", "double_array", f"Known ideal weights W_{j}* (p values), for error reports."),
            Spec(f"player_{j}.B", "double_array", f"Model linear: input matrix B_{j}, n x m_{j} row-major."),
        ]
    return specs


RUN_SPECS = [
    Spec("time_step", "double", "Control step h in seconds (simulated time per step).", None, 0.0, math.inf),
    Spec("duration", "double", "Simulated duration of the run in seconds.", None, 0.0, math.inf),
    Spec("integrator", "string", "Monolithic simulator only: euler (what the graph does) or rk4.", "euler"),
    Spec("mode", "string", "lockstep (deterministic, waits for every player) or realtime (timers).", "lockstep"),
    Spec("initial_state", "double_array", "Initial state x(0), n values."),
    Spec("record_every", "integer", "Diagnostics are published every this many steps (and at the last).", 1, 1, INT_MAX),
    Spec("control_rate", "double", "Realtime mode: timer rate in Hz (0 = 1 / time_step).", 0.0, 0.0, math.inf),
    Spec("learning_rate", "double", "Realtime mode: rate of the learning update and the actor-weights exchange in Hz, "
         "a divisor of control_rate (0 = control_rate).", 0.0, 0.0, math.inf),
    Spec("measurement_noise", "double", "Standard deviation of the noise the plant adds to the state it publishes.", 0.0, 0.0, math.inf),
    Spec("noise_seed", "integer", "Seed of the measurement noise.", 0, 0, INT_MAX),
    Spec("state_bound", "double", "|x|_inf beyond which the run has diverged (0 = 100 x max(|x(0)|, the extrapolation boxes)).",
         0.0, 0.0, math.inf),
    Spec("weight_bound", "double", "|W_c|, |W_a| beyond which the run has diverged (0 = 1e6 x max(1, |W(0)|, |W*|)).",
         0.0, 0.0, math.inf),
    Spec("settle_tolerance", "double", "A player has settled when its weights move by less than this times max(1, |W_c|) "
         "per second over the last tenth of the run.", 1e-2, 0.0, math.inf),
    Spec("step_check", "string", "A learning step above the largest stable one estimated at start: refuse, warn or off.",
         "refuse"),
]

LEARNER_SPECS = [
    Spec("eta_c1", "double", "Critic gain on the trajectory Bellman error (> 0).", None, 0.0, math.inf, False),
    Spec("eta_c2", "double", "Critic gain on the extrapolated Bellman errors (>= 0).", None, 0.0, math.inf, False),
    Spec("eta_a1", "double", "Actor gain towards the critic (> 0).", None, 0.0, math.inf, False),
    Spec("eta_a2", "double", "Actor damping gain (>= 0).", None, 0.0, math.inf, False),
    Spec("beta", "double", "Forgetting factor of the least-squares gain (>= 0).", None, 0.0, math.inf, False),
    Spec("nu", "double", "Normalisation gain of rho = 1 + nu omega' Gamma omega (> 0).", None, 0.0, math.inf, False),
    Spec("gamma_max", "double", "Saturation bound of ||Gamma|| (> 0).", None, 0.0, math.inf, False),
    Spec("gamma_initial", "double", "Initial least-squares gain Gamma(0) = gamma_initial I (> 0).", None, 0.0, math.inf),
    Spec("critic_initial", "double_array", "Initial critic weights W_c(0), p values."),
    Spec("actor_initial", "double_array", "Initial actor weights W_a(0), p values."),
    Spec("extrapolation.kind", "string", "Extrapolation points: grid, random, list or none.", "none"),
    Spec("extrapolation.low", "double_array", "Lower corner of the extrapolation box, n values."),
    Spec("extrapolation.high", "double_array", "Upper corner of the extrapolation box, n values."),
    Spec("extrapolation.counts", "integer_array", "Grid: points per axis (1 or n values)."),
    Spec("extrapolation.num_points", "integer", "Random: number of points.", None, 1, INT_MAX),
    Spec("extrapolation.seed", "integer", "Random: seed.", None, 0, INT_MAX),
    Spec("extrapolation.points", "double_array", "List: M x n points, row-major."),
    Spec("probing.amplitude", "double", "Probing signal amplitude a (baseline exploration).", None, 0.0, math.inf),
    Spec("probing.frequencies", "double_array", "Probing signal frequencies w_k in rad/s."),
    Spec("identifier.enabled", "bool", "Identify the drift f(x) = Y(x) theta online instead of using the true f."),
    Spec("identifier.theta_initial", "double_array", "Initial estimate theta_hat(0), q values (default zeros)."),
    Spec("identifier.gain", "double", "k_theta of the identifier law (0 = auto, normalised by the stack).", None, 0.0, math.inf),
    Spec("identifier.step_fraction", "double", "Auto gain: h k lambda_max(Gamma S), below 2.", None, 0.0, 2.0),
    Spec("identifier.gamma", "double_array", "Gamma_theta: q values (diagonal) or q x q row-major (default identity)."),
    Spec("identifier.instantaneous_gain", "double", "Weight of the latest pair beside the stack (0 = off).", None, 0.0, math.inf),
    Spec("identifier.stack_size", "integer", "History stack size M_theta.", None, 1, INT_MAX),
    Spec("identifier.window", "integer", "Steps per recorded pair.", None, 1, INT_MAX),
    Spec("identifier.pair_form", "string", "integral (default; derivative-free) or derivative (Savitzky-Golay x').", None),
    Spec("identifier.window_stride", "integer", "Integral pairs: a new pair every this many steps (sliding windows); "
                                                "0 = window (disjoint windows).", None, 0, INT_MAX),
    Spec("identifier.stack", "string", "select (default: stack_size pairs kept by lambda_min) or accumulate (the "
                                       "least-squares sums over every pair).", None),
    Spec("identifier.quadrature", "string", "Integral pairs: rectangle (default; exact for the graph's Euler plant) or "
                                            "trapezoid (a continuous-time plant: a robot, a simulator).", None),
    Spec("identifier.derivative_window", "integer", "Derivative form: Savitzky-Golay frame length (odd).", None, 1, INT_MAX),
    Spec("identifier.derivative_order", "integer", "Derivative form: Savitzky-Golay polynomial order.", None, 1, INT_MAX),
    Spec("identifier.excitation.mode", "string", "Finite excitation: auto (while the stack is ill-conditioned), on or off.", None),
    Spec("identifier.excitation.amplitude", "double", "Excitation amplitude.", None, 0.0, math.inf),
    Spec("identifier.excitation.frequencies", "double_array", "Excitation base frequencies in rad/s."),
    Spec("identifier.excitation.duration", "double", "Longest excitation in seconds from the start.", None, 0.0, math.inf),
    Spec("identifier.excitation.threshold", "double", "Stack lambda_min / lambda_max that counts as identified.", None, 0.0, 1.0),
    Spec("identifier.excitation.seed", "integer", "Seed of the excitation's frequencies and phases.", None, 0, INT_MAX),
    Spec("identifier.identify_inputs", "bool", "Identify the input gains g_i with f (the unknowns become theta and theta_g)."),
    Spec("identifier.input_gains_initial", "double_array", "Initial estimate of the input gains theta_g(0) (default zeros)."),
    Spec("identifier.input_gain_tolerance", "double", "Given g_i: the relative mismatch with the data that is warned of.",
         None, 0.0, math.inf),
]


def _coerce(full_name: str, kind: str, value):
    """The override ``value`` as the schema type, or ConfigError naming the parameter."""
    try:
        if kind == "double":
            if isinstance(value, (bool, str, list, tuple)):
                raise TypeError
            return float(value)
        if kind == "integer":
            if isinstance(value, (bool, str, list, tuple)) or float(value) != int(value):
                raise TypeError
            return int(value)
        if kind == "double_array":
            values = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else [value]
            if any(isinstance(v, (bool, str)) for v in values):
                raise TypeError
            return [float(v) for v in values]
        if kind == "integer_array":
            values = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else [value]
            if any(isinstance(v, (bool, str)) or float(v) != int(v) for v in values):
                raise TypeError
            return [int(v) for v in values]
        if kind == "bool":
            if not isinstance(value, bool):
                raise TypeError
            return value
        return str(value)
    except (TypeError, ValueError, OverflowError):
        wanted = {"double": "a number", "integer": "an integer", "double_array": "a list of numbers",
                  "integer_array": "a list of integers", "string": "a string", "bool": "true or false"}[kind]
        raise ConfigError(full_name, f"must be {wanted}, got {value!r}") from None


def _descriptor(spec: Spec, full_name: str) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=full_name, type=_TYPES[spec.kind], description=spec.description, read_only=spec.read_only,
    )
    if spec.low is not None:
        if spec.kind == "double":
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        elif spec.kind == "integer":
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=0)]
    return descriptor


def _nest(tree: dict, dotted: str, value) -> None:
    *parents, leaf = dotted.split(".")
    for key in parents:
        tree = tree.setdefault(key, {})
    tree[leaf] = value


def _collect_group(group: str, specs: list[Spec], overrides: dict, tree: dict, declarations: list, extra_prefix: bool = False) -> None:
    """Values of ``group.<spec>`` (override or default) into ``tree`` and ``declarations``."""
    for spec in specs:
        full = f"{group}.{spec.name}"
        if full in overrides:
            value = _coerce(full, spec.kind, overrides[full].value)
        elif spec.default is not None:
            value = spec.default
        else:
            continue  # optional and absent (e.g. game.A for a non-linear model)
        declarations.append((full, value, _descriptor(spec, full)))
        _nest(tree, full, value)
    if extra_prefix:
        # A user model (module.path:factory) may take parameters of its own under game.*.
        known = {f"{group}.{spec.name}" for spec in specs}
        for full, parameter in overrides.items():
            if full.startswith(group + ".") and full not in known:
                descriptor = ParameterDescriptor(name=full, description="Model parameter.", read_only=True, dynamic_typing=True)
                declarations.append((full, parameter.value, descriptor))
                _nest(tree, full, parameter.value)


def _declare(node, declarations) -> None:
    from rclpy.exceptions import InvalidParameterValueException

    for name, value, descriptor in declarations:
        try:
            node.declare_parameter(name, value, descriptor, ignore_override=True)
        except InvalidParameterValueException as exc:  # a range: config.py checks first, this is the backstop
            raise ConfigError(name, str(exc)) from None


def _overrides(node) -> dict:
    # rclpy keeps the params-file and -p values for this node here; there is no public getter.
    return dict(node._parameter_overrides)


def _num_players(overrides: dict) -> int:
    if "game.num_players" in overrides:
        value = _coerce("game.num_players", "integer", overrides["game.num_players"].value)
    elif "game.input_dims" in overrides:
        value = len(_coerce("game.input_dims", "integer_array", overrides["game.input_dims"].value))
    else:
        raise ConfigError("game.input_dims", "is required (is the params file given with --ros-args --params-file?)")
    if value < 1:
        raise ConfigError("game.num_players", f"must be positive, got {value}")
    return value


def _name_the_node(function):
    """A ConfigError raised while a node is being built carries the node's logger name
    (``nash_cl.player_1``): run_node has no node then, but its one-line message names it."""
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
    _collect_group("game", _game_specs(_num_players(overrides)), overrides, shared, declarations, extra_prefix=True)
    _collect_group("run", RUN_SPECS, overrides, shared, declarations)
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
        _collect_group("learner", LEARNER_SPECS, overrides, learner, declarations)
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
def declare_node_parameter(node, name: str, default, description: str, low=None, high=None, read_only=True):
    """A node-specific parameter (player_index, expected_subscribers, ...) with a descriptor."""
    kind = {bool: "bool", int: "integer", float: "double", str: "string"}[type(default)]
    overrides = _overrides(node)
    value = _coerce(name, kind, overrides[name].value) if name in overrides else default
    spec = Spec(name, kind, description, default, low, high, read_only)
    if low is not None and not (low <= value <= high):
        raise ConfigError(name, f"must be in [{low}, {high}], got {value}")
    node.declare_parameter(name, value, _descriptor(spec, name), ignore_override=True)
    return value


def _rcl_reason(exc) -> str:
    """rcl's error text without its C source locations (', at /path/file.c:123')."""
    text = str(exc).replace("failed to initialize rcl: ", "")
    return re.sub(r", at [^,]*\.c:\d+", "", text).strip()


def _params_file_problem(args) -> Optional[str]:
    """What rcl's params-file parser would refuse with its own error log (and a traceback
    from rclpy.init) that can be named here first: a key whose value is a list holding
    lists or mappings. None if nothing is found (rcl still has the last word)."""
    import yaml

    paths = [args[i + 1] for i, arg in enumerate(args[:-1]) if arg == "--params-file"]

    def walk(tree, prefix):
        if isinstance(tree, dict):
            for key, value in tree.items():
                found = walk(value, f"{prefix}.{key}" if prefix else str(key))
                if found:
                    return found
        elif isinstance(tree, list) and any(isinstance(v, (list, dict)) for v in tree):
            return f"{prefix}: must be a flat list (matrices are row-major lists), got {tree!r}"
        return None

    for path in paths:
        try:
            with open(path) as handle:
                document = yaml.safe_load(handle)
        except (OSError, yaml.YAMLError):
            continue  # rcl reports it
        if isinstance(document, dict):
            for section in document.values():
                found = walk(section.get("ros__parameters") if isinstance(section, dict) else None, "")
                if found:
                    return f"{path}: {found}"
    return None


def run_node(factory, args=None, name: str = "nash_cl") -> int:
    """rclpy.init, build the node, spin it until it finishes; exit code 2 on a ConfigError.

    A bad configuration ends the process with one line naming the parameter and no
    traceback: that is what a user reads when ``ros2 run`` refuses a params file.
    """
    import faulthandler
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions

    from .dds import use_discovery, use_graph_profiles
    from .node_util import STOP
    from .run_options import parse_node_argv
    from .teardown import shut_down

    use_graph_profiles()
    # The shared run options (--duration, --hosts, ...) become ROS arguments and the
    # discovery range before rclpy starts; argparse exits 2 with its usage on a bad one.
    argv, options = parse_node_argv(list(sys.argv if args is None else args), name)
    discovery = use_discovery(options.hosts)

    # SIGUSR1 dumps every thread's Python stack into the node's log: the launcher sends it to
    # a node that does not exit after the run finished, before stopping it.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    faulthandler.enable(all_threads=True)  # a crash (SIGSEGV, SIGABRT) leaves the stacks there too
    # Signals set a flag that the spin loop sees (node_util.StopRequest), instead of rclpy's
    # handler shutting the context down under the executor.
    problem = _params_file_problem(argv)
    if problem:
        print(f"[FATAL] [{time.time():.9f}] [{name}]: bad params file {problem}", file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.UnknownROSArgsError as exc:
        print(f"[FATAL] [{time.time():.9f}] [{name}]: unknown arguments {_rcl_reason(exc)} (run options: --help)",
              file=sys.stderr, flush=True)
        return 2
    except _rclpy.RCLError as exc:  # rcl's own YAML parser refused the params file
        print(f"[FATAL] [{time.time():.9f}] [{name}]: bad params file: {_rcl_reason(exc)}", file=sys.stderr, flush=True)
        return 2
    signal.signal(signal.SIGINT, STOP)
    signal.signal(signal.SIGTERM, STOP)
    node = None
    code = 1  # an unexpected exception on its way out
    try:
        node = factory()
        node.get_logger().info(f"{discovery}; namespace {node.get_namespace()}")
        code = int(node.run() or 0)
    except ConfigError as exc:
        logger = getattr(exc, "logger_name", None) or (name if node is None else node.get_logger().name)
        rclpy.logging.get_logger(logger).fatal(f"bad parameter {exc}")
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        shut_down(node, code)
    # Everything is published, acknowledged and torn down: skip the interpreter's own
    # finalisation of rclpy, numpy and the modules (about 0.3 s of every node's exit here).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
