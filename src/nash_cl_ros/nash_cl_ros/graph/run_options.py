"""The run spec: one set of command-line options that ``run_game.sh`` and every node script
(``plant.sh``, ``player.sh``, ``coordinator.sh``, ``recorder.sh``, ``robot_bridge.sh``) take, so
that a game started by hand on three machines takes the same words as on one.

    --duration S  --mode lockstep|realtime  --control-rate HZ  --learning-rate HZ
    --measurement-noise SIGMA  --sample-period S  --namespace NS  --hosts local|subnet  --peer-timeout S
    --record / --no-record  --extra-subscribers K

Each option becomes what the node reads: ``run.*`` and node parameters as ``-p`` ROS
arguments (after the params file, so they win over it), the namespace as ``-r __ns:=``, and
``--hosts`` as ROS 2's discovery range (``graph/dds.py``) before rclpy starts. Arguments that
are not run options are ROS arguments, as the scripts have always taken them
(``scripts/plant.sh CONFIG -p run.duration:=2`` still works). No rclpy import here.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Optional

DEFAULT_NAMESPACE = "/nash_cl"
DEFAULT_PEER_TIMEOUT_S = 120.0
HOSTS = ("local", "subnet")
# option dest -> run.* parameter
RUN_PARAMETERS = {
    "duration": "run.duration",
    "mode": "run.mode",
    "control_rate": "run.control_rate",
    "learning_rate": "run.learning_rate",
    "measurement_noise": "run.measurement_noise",
    "sample_period": "run.sample_period",
}
# Which parameters each executable declares: a -p that a node does not declare is warned
# about as a typo (params.warn_unused_overrides), so each node is given only its own.
NODE_PARAMETERS = {
    "plant": ("run", "peer_timeout", "record", "extra_subscribers"),
    "player": ("run", "peer_timeout"),
    "coordinator": ("run", "peer_timeout"),
    "recorder": ("run",),
    "robot_bridge": ("run",),
    "mujoco_robot": ("run",),
}


@dataclass
class RunOptions:
    duration: Optional[float] = None
    mode: Optional[str] = None
    control_rate: Optional[float] = None
    learning_rate: Optional[float] = None
    measurement_noise: Optional[float] = None
    sample_period: Optional[float] = None
    namespace: Optional[str] = None
    hosts: str = "local"
    peer_timeout: Optional[float] = None
    record: Optional[bool] = None
    extra_subscribers: int = 0
    ros_args: list = field(default_factory=list)  # everything else, for rcl

    def to_argv(self) -> list:
        """These options as command-line words again (the launcher gives them to its nodes)."""
        words = []
        for dest in (*RUN_PARAMETERS, "namespace", "peer_timeout"):
            value = getattr(self, dest)
            if value is not None:
                words += [f"--{dest.replace('_', '-')}", str(value)]
        words += ["--hosts", self.hosts]
        if self.record is not None:
            words.append("--record" if self.record else "--no-record")
        if self.extra_subscribers:
            words += ["--extra-subscribers", str(self.extra_subscribers)]
        return words

    def run_overrides(self) -> dict:
        """{"duration": 2.0, ...}: the run.* values given, for core.config.sections.load_params_file."""
        return {dest: getattr(self, dest) for dest in RUN_PARAMETERS if getattr(self, dest) is not None}

    def resolved_namespace(self) -> str:
        """The namespace: --namespace, else one given as a ROS remap, else /nash_cl."""
        if self.namespace is not None:
            return normalise_namespace(self.namespace)
        for arg in self.ros_args:
            if arg.startswith("__ns:="):
                return normalise_namespace(arg.split(":=", 1)[1])
        return DEFAULT_NAMESPACE

    def namespace_args(self) -> list:
        """``-r __ns:=NS`` for --namespace, put first: rcl applies the first matching remap.
        Without it a node keeps ROS's own default (the node scripts and the launcher give
        /nash_cl unless told otherwise)."""
        return [] if self.namespace is None else ["-r", f"__ns:={normalise_namespace(self.namespace)}"]

    def parameter_args(self, executable: str) -> list:
        """``-p`` ROS arguments that carry these options to ``executable`` (-p wins over the
        params file)."""
        args = []
        takes = NODE_PARAMETERS.get(executable, ())
        if "run" in takes:
            for dest, name in RUN_PARAMETERS.items():
                value = getattr(self, dest)
                if value is not None:
                    args += ["-p", f"{name}:={value}"]
        if "peer_timeout" in takes and self.peer_timeout is not None:
            args += ["-p", f"peer_timeout:={self.peer_timeout}"]
        if "record" in takes and self.record is not None:
            args += ["-p", f"record:={'true' if self.record else 'false'}"]
        if "extra_subscribers" in takes and self.extra_subscribers:
            args += ["-p", f"extra_subscribers:={self.extra_subscribers}"]
        return args


def normalise_namespace(namespace: str) -> str:
    return "/" + namespace.strip("/") if namespace.strip("/") else "/"


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text}")
    return value


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text}")
    return value


def add_run_options(parser, record_default: bool = False) -> None:
    """The shared options on ``parser`` (the launcher records by default, a node script does
    not: there the recorder is a node of its own, ``scripts/recorder.sh``)."""
    group = parser.add_argument_group("run options (the same for run_game.sh and every node script)")
    group.add_argument("--duration", type=_positive, help="simulated seconds (run.duration)")
    group.add_argument("--mode", choices=("lockstep", "realtime"), help="run.mode")
    group.add_argument("--control-rate", type=_non_negative, metavar="HZ", help="realtime: timer rate in Hz (run.control_rate)")
    group.add_argument("--learning-rate", type=_non_negative, metavar="HZ",
                       help="realtime: learning updates and weight exchanges per second, a divisor of the control rate "
                            "(run.learning_rate)")
    group.add_argument("--measurement-noise", type=_non_negative, metavar="SIGMA",
                       help="standard deviation of the noise the plant adds to the state it publishes (run.measurement_noise)")
    group.add_argument("--sample-period", type=_non_negative, metavar="S",
                       help="seconds between the plant's (robot's) samples, a whole multiple of run.time_step: the "
                            "learning laws take sample_period / time_step steps a sample (run.sample_period; 0: time_step)")
    group.add_argument("--namespace", metavar="NS", help=f"ROS namespace of the graph (default {DEFAULT_NAMESPACE} in the "
                                                         "scripts and run_game)")
    group.add_argument("--hosts", choices=HOSTS, default="local",
                       help="where the game's nodes run: local (this machine; the default) or subnet (other machines "
                            "on the local network). ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS and ROS_DOMAIN_ID, "
                            "where set, win")
    group.add_argument("--peer-timeout", type=_non_negative, metavar="S",
                       help=f"give up (exit 3) after waiting this long for the game's other nodes at start-up "
                            f"(default {DEFAULT_PEER_TIMEOUT_S:g}; 0 waits for ever)")
    group.add_argument("--record", dest="record", action="store_true", default=None,
                       help="a recorder takes part (the plant waits for it)" + (" (the default)" if record_default else ""))
    group.add_argument("--no-record", dest="record", action="store_false", help="no recorder")
    group.add_argument("--extra-subscribers", type=_count, default=0, metavar="K",
                       help="subscribers of state beyond the game's own (monitors, other robots' nodes) the plant waits for")


def _split_ros_sections(args: list) -> tuple[list, list]:
    """(the program's own arguments, the ROS arguments without their --ros-args / -- marks)."""
    own, ros = [], []
    inside = False
    for arg in args:
        if arg == "--ros-args":
            inside = True
        elif arg == "--" and inside:
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def parse_node_argv(argv: list, executable: str, extra=None) -> tuple[list, RunOptions]:
    """A node's argv -> (the argv for rclpy.init, the run options). Unknown arguments outside a
    --ros-args section are taken as ROS arguments (the scripts' habit); rcl refuses what it
    does not know. ``extra(parser)`` adds a node's own options (the recorder's --out)."""
    program, rest = argv[0], list(argv[1:])
    own, ros = _split_ros_sections(rest)
    parser = argparse.ArgumentParser(prog=executable, add_help=True, allow_abbrev=False,
                                     description=f"nash_cl {executable} node; ROS arguments go after --ros-args")
    add_run_options(parser)
    if extra is not None:
        extra(parser)
    options, unknown = parser.parse_known_args(own)
    # In order: the --ros-args sections (the scripts put the params file first), the bare ROS
    # arguments, then the options as -p: for one parameter the later value wins in rcl.
    ros = ros + unknown
    # Typed again as RunOptions; the node's own extras stay on the namespace object.
    run = RunOptions(**{name: getattr(options, name) for name in RunOptions.__dataclass_fields__ if name != "ros_args"},
                     ros_args=ros)
    run.extras = options
    return [program, "--ros-args", *run.namespace_args(), *ros, *run.parameter_args(executable), "--"], run
