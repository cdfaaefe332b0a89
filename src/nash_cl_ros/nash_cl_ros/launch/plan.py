"""The plan of a run: its settings checked before any process starts, and one command per node
started here (``make_plan``); ``--nodes`` and ``--robot`` choose which.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..core.config.params_file import normalised_copy
from ..core.config.sections import load_params_file, read_params_file
from ..core.errors import ConfigError
from ..core.runs.step_limit import check_graph_learning_step
from ..graph.dds import use_discovery
from ..graph.run_options import RunOptions
from ..graph.supervisor import executable

# Nodes that serve the game rather than play it: they run until the launcher stops them,
# after the game's own nodes have exited (the recorder last).
SERVICE_NODES = ("recorder", "mujoco_robot", "robot_bridge")


def _run_options(args) -> RunOptions:
    return RunOptions(**{name: getattr(args, name) for name in RunOptions.__dataclass_fields__ if name != "ros_args"})


def local_nodes(text, num_players: int, robot: bool = False) -> set:
    """--nodes LIST -> the node names to start here; ConfigError on a name the game has not."""
    known = ["plant", "coordinator", "recorder"] + [f"player_{i}" for i in range(1, num_players + 1)]
    if robot:
        known = ["mujoco_robot", "robot_bridge"] + known[1:]
    if text is None:
        return set(known)
    chosen = set()
    for name in (part.strip() for part in text.split(",") if part.strip()):
        if name == "players":
            chosen.update(k for k in known if k.startswith("player_"))
        elif name in known:
            chosen.add(name)
        else:
            raise ConfigError("--nodes", f"no node {name!r} in this game; the nodes are {', '.join(known)} (or players)")
    return chosen


def robot_topics(config_path: str) -> list[str]:
    """The robot's own topics a robot run records beside the graph's, as the recorder's
    ``robot_topics`` entries ``TOPIC=pkg/msg/Type:reliability``: the bridge's state topic (with
    the reliability it subscribes with, so the recorder matches the same publishers) and its
    command topic (reliable, as the bridge publishes)."""
    from ..robot.robot_bridge_node import PARAMETERS  # its defaults, for the keys the file leaves out

    _, nodes = read_params_file(config_path)
    given = nodes.get("robot_bridge", {})

    def value(key):
        return given.get(key, PARAMETERS[key][0])

    return [f"{value('state_topic')}={value('state_type')}:{value('state_reliability')}",
            f"{value('command_topic')}={value('command_type')}:reliable"]


def robot_nodes(config_path: str, options: RunOptions) -> list:
    """The simulated robot and the bridge, in place of the plant (``--robot``): the robot in the
    root namespace like a ros2_control robot, the bridge in the graph's; both configured by the
    params file (its ``mujoco_robot`` and ``robot_bridge`` sections) and the run options."""
    robot_options = dataclasses.replace(options, namespace="/")
    return [
        ("robot_bridge", executable("robot_bridge") + ["--ros-args", "--params-file", config_path, "--"] + options.to_argv()),
        ("mujoco_robot", executable("mujoco_robot") + ["--ros-args", "--params-file", config_path, "--"] + robot_options.to_argv()),
    ]


ONE_PROCESS = "host"  # the name of the process that hosts a machine's nodes with --one-process


def one_process(nodes: list, config_path: str, options: RunOptions) -> list:
    """The nodes started here, the recorder apart, as one process (launch.host): each still its
    own node with its own name, namespace and parameters, all on one executor."""
    hosted = [name for name, _ in nodes if name != "recorder"]
    if len(hosted) < 2:
        return nodes
    kinds = [f"player:{name.split('_')[1]}" if name.startswith("player_") else name for name in hosted]
    command = [sys.executable, "-m", "nash_cl_ros.launch.host", *kinds,
               "--ros-args", "--params-file", config_path, "--"] + options.to_argv()
    return [(name, cmd) for name, cmd in nodes if name == "recorder"] + [(ONE_PROCESS, command)]


@dataclass
class Plan:
    """What to start: the run's settings and one command per node started here."""

    args: argparse.Namespace
    config: object  # core.config.sections.GameConfig
    game: object  # core.games.game.Game
    options: RunOptions
    namespace: str
    record: bool
    out_dir: str
    log_dir: Path
    nodes: list  # (name, command) in start order: consumers first, the plant (or robot) last
    discovery: str


def make_plan(args) -> Plan | int:
    """The run's settings, checked before any process starts, and every node's command; an exit
    code (2) with one line on a bad input."""
    options = _run_options(args)
    options.record = args.record is not False  # the launcher records unless --no-record
    config_path = os.path.abspath(args.config)
    try:
        config = load_params_file(config_path, options.run_overrides())  # fail fast, before any process
        robot_period = config.run.control_sample_period if getattr(args, "robot", False) else None
        if robot_period is not None:
            # The robot samples at the control rate: each sample is that many learning steps,
            # and the identifiers' windows count them (unset, a 200 Hz sample would count as one
            # 1 ms step and a 50-step window would span 250 ms).
            options.sample_period = robot_period
            config = load_params_file(config_path, options.run_overrides())
        game = config.game.build()
        # a learning step the laws cannot take (the players learn over their buffered samples at run.time_step)
        step_warning = check_graph_learning_step(config, game, buffered=True)
        here = local_nodes(args.nodes, config.game.num_players, getattr(args, "robot", False))
    except ConfigError as exc:
        print(f"run_game: error: {exc}", file=sys.stderr)
        return 2
    if step_warning:
        print(f"run_game: warning: {step_warning}", file=sys.stderr)
    namespace = options.namespace = options.resolved_namespace()
    record = options.record and "recorder" in here
    if record and importlib.util.find_spec("nash_cl_ros.recording.recorder_node") is None:
        print("run_game: warning: no recorder (nash_cl_ros.recording.recorder_node) installed; not recording", file=sys.stderr)
        record = False
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out_dir = os.path.abspath(args.out or os.path.join("runs", stamp))
    if record and os.path.exists(out_dir) and os.listdir(out_dir):
        print(f"run_game: error: --out {out_dir} exists and is not empty", file=sys.stderr)
        return 2
    log_dir = Path("log") / "graph" / f"{stamp}-{os.getpid()}"
    log_dir.mkdir(parents=True, exist_ok=True)
    config_path = normalised_copy(config_path, log_dir)  # what rcl reads as simulate does: [1, -0.5] -> [1.0, -0.5]

    # Every node is given the params file and the same run options as this launcher had
    # (graph/run_options.py), so that it runs exactly what a node script with those words runs.
    # The plant also waits for this launcher's own subscription of `state` (one extra), so
    # that it is surely matched before the run can end.
    if not record:
        options.record = options.record and "recorder" not in here  # a recorder elsewhere still counts
    shared = ["--ros-args", "--params-file", config_path, "--"] + options.to_argv()
    nodes = []
    if record:
        Path(out_dir).parent.mkdir(parents=True, exist_ok=True)
        nodes.append(("recorder", executable("recorder") + shared + ["--out", out_dir]))
    for i in range(1, config.game.num_players + 1):
        nodes.append((f"player_{i}", executable("player") + shared
                       + ["--ros-args", "-r", f"__node:=player_{i}", "-p", f"player_index:={i}", "--"]))
    nodes.append(("coordinator", executable("coordinator") + shared))
    plant_options = dataclasses.replace(options, extra_subscribers=options.extra_subscribers + 1)
    nodes.append(("plant", executable("plant") + ["--ros-args", "--params-file", config_path, "--"] + plant_options.to_argv()))
    if getattr(args, "robot", False):
        nodes = nodes[:-1] + robot_nodes(config_path, options)
        if record:  # the robot's own topics too: what a user replays in Foxglove beside the graph's
            entries = ",".join(f'"{entry}"' for entry in robot_topics(config_path))
            nodes = [(name, command + ["--ros-args", "-p", f"robot_topics:=[{entries}]", "--"] if name == "recorder"
                      else command) for name, command in nodes]
    nodes = [(name, command) for name, command in nodes if name in here]
    if getattr(args, "one_process", False):
        nodes = one_process(nodes, config_path, plant_options)
    discovery = use_discovery(options.hosts)  # the nodes inherit it
    return Plan(args, config, game, options, namespace, record, out_dir, log_dir, nodes, discovery)

