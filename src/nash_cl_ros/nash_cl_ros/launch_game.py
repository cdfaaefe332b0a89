"""run_game: start the whole graph, one process per node, as a user would; show progress;
stop everything cleanly; print the same per-player table as ``simulate``.

    python -m nash_cl_ros.launch_game [CONFIG] [RUN OPTIONS] [--out DIR] [--nodes LIST] [--json FILE]

RUN OPTIONS are those of every node script (graph/run_options.py: --duration, --mode,
--control-rate, --namespace, --hosts local|subnet, --no-record, ...). ``--nodes`` starts only
some nodes here, for a game whose other nodes run on other machines.

``scripts/run_game.sh`` is this after a first-use setup. ROS 2's ``launch`` is not
available as wheels, so this is a plain process supervisor: each node is the installed
executable (``ros2 run nash_cl_ros <exe>`` where the ROS 2 command line exists), started
with ``--ros-args --params-file CONFIG`` in the graph's namespace. The launcher itself is
a small rclpy node that watches ``status``, ``diagnostics`` and ``state``.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.config.sections import load_params_file
from .core.runs.divergence import Divergence
from .core.errors import ConfigError
from .graph.message_checks import SequenceLock
from .core.results.progress import ProgressLine, progress_text
from .core.runs.step_limit import check_graph_learning_step
from .core.results.summary import format_table, summarize, unsettled_warning, write_json
from .graph.dds import use_discovery, use_graph_profiles
from .graph.node_util import DIVERGED_EXIT, sequence_number, subscribe_with_info
from .graph.run_options import RunOptions, add_run_options


def process_start_time() -> float:
    """Wall time (time.time()) at which this process was started: the user's command.

    ``scripts/run_game.sh`` execs this interpreter, and the venv's bootstrapper re-executes it
    once, both in the same process, so its start time (/proc/self/stat) is the command's."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return time.time() - (uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return time.time()


# Nodes that serve the game rather than play it: they run until the launcher stops them,
# after the game's own nodes have exited (the recorder last).
SERVICE_NODES = ("recorder", "mujoco_robot", "robot_bridge")
FINISH_GRACE_S = 10.0  # wall seconds a node may take to exit by itself after "finished"
STOP_TIMEOUT_S = 5.0  # after SIGINT, before SIGTERM (and again before SIGKILL)


def add_arguments(parser) -> None:
    parser.add_argument("config", nargs="?", default="config/two_player.yaml", help="ROS 2 params file (default %(default)s)")
    add_run_options(parser, record_default=True)
    parser.add_argument("--out", metavar="DIR", help="recording directory to create (default runs/<UTC timestamp>/)")
    parser.add_argument("--nodes", metavar="LIST",
                        help="start only these nodes here, comma-separated (plant, coordinator, recorder, player_<i>, "
                             "players); the others run elsewhere, started with the node scripts (default: all)")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON (the schema of simulate --json)")
    parser.add_argument("--timeout", type=float, help="give up after this many wall seconds (default: none)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--robot", action="store_true",
                        help="play on the simulated robot (mujoco_robot and robot_bridge, configured by the params file's "
                             "sections of those names) in place of the plant: scripts/run_robot.sh")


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


def robot_nodes(config_path: str, options: RunOptions) -> list:
    """The simulated robot and the bridge, in place of the plant (``--robot``): the robot in the
    root namespace like a ros2_control robot, the bridge in the graph's; both configured by the
    params file (its ``mujoco_robot`` and ``robot_bridge`` sections) and the run options."""
    robot_options = dataclasses.replace(options, namespace="/")
    return [
        ("robot_bridge", executable("robot_bridge") + ["--ros-args", "--params-file", config_path, "--"] + options.to_argv()),
        ("mujoco_robot", executable("mujoco_robot") + ["--ros-args", "--params-file", config_path, "--"] + robot_options.to_argv()),
    ]


def executable(name: str) -> list[str]:
    """How to start node executable ``name``: ``ros2 run`` if there is a ROS 2 CLI, else the
    same installed file that ``ros2 run`` would start."""
    if shutil.which("ros2"):
        return ["ros2", "run", "nash_cl_ros", name]
    from ament_index_python.packages import get_package_prefix

    return [os.path.join(get_package_prefix("nash_cl_ros"), "lib", "nash_cl_ros", name)]


class Child:
    def __init__(self, name: str, command: list[str], log_dir: Path):
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self.log = open(self.log_path, "wb")
        # Own session: a Ctrl-C in the terminal reaches the launcher only, which then
        # stops the nodes in order (the recorder last, so that it records the end).
        self.process = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)

    def poll(self):
        return self.process.poll()

    def tail(self, lines: int = 15) -> str:
        if not self.log.closed:
            self.log.flush()
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(f"  {self.name}| {line}" for line in text[-lines:])

    def dump_stacks(self) -> None:
        """Ask the node for its Python stacks (faulthandler on SIGUSR1, see params.run_node)."""
        try:
            os.kill(self.process.pid, signal.SIGUSR1)
            time.sleep(0.2)
        except ProcessLookupError:
            pass

    def stop(self, timeout: float = STOP_TIMEOUT_S) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each after ``timeout`` seconds."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.process.poll() is not None:
                break
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        code = self.process.wait()
        self.log.close()
        return code


class Monitor:
    """The launcher's view of the graph: latest status, diagnostics per player, state."""

    def __init__(self, context, namespace: str, num_players: int, realtime: bool, config=None):
        from nash_cl_msgs.msg import GameStatus, LearningDiagnostics, State
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from .graph import topics
        from rclpy.executors import SingleThreadedExecutor

        self.node = Node("run_game", namespace=namespace, context=context, start_parameter_services=False)
        self.status = None
        self.diagnostics = [None] * num_players
        self.state = None
        self.first_state = None  # (step, stamp) of the first state seen, on the plant's clock
        self.received = 0
        self.finished_wall = None
        self.last_state_wall = None  # time.time() when the newest state was taken
        # A state is believed only if it fits the game (graph.message_checks) and a step the
        # plant can reach: a foreign State must not become the run's result.
        self.state_dim = None if config is None else config.game.state_dim
        self.input_total = None if config is None else sum(config.game.input_dims)
        self.max_step = None if config is None else (
            2 * int(config.run.duration * config.run.rate) + 1000 if realtime else config.run.num_steps)
        self.refused_states = 0
        self.diverged = None  # the nash_cl_msgs/Divergence that ended the run, from status or diagnostics
        # Status from the coordinator's writer only (its publication sequence): a foreign
        # "finished" must not end the watch of a running game.
        self.status_lock = SequenceLock()
        self.num_players, self.mode = (None, None) if config is None else (num_players, config.run.mode)
        self.refused_status = 0
        subscribe_with_info(self.node, GameStatus, topics.STATUS, self._on_status, topics.MONITOR_QOS)
        self.node.create_subscription(LearningDiagnostics, topics.DIAGNOSTICS, self._on_diag, topics.MONITOR_QOS)
        # The result: the coordinator's latched last learning state of each player (transient
        # local, so it arrives even if diagnostics from a player were matched late).
        self.final = [None] * num_players
        for i in range(num_players):
            self.node.create_subscription(LearningDiagnostics, topics.checkpoint_topic(i + 1), self._on_checkpoint,
                                          topics.CHECKPOINT_QOS)
        # Not the EventsExecutor: with spin_once(timeout) in a loop it stops dispatching here.
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        # The state comes once per control step; only the newest matters here. It has a node
        # and executor of its own that is looked at a few times a second (depth 1: the
        # middleware keeps the newest while this process is busy elsewhere), so watching
        # costs the graph next to nothing. Status and diagnostics are taken as they come.
        self.state_node = Node("run_game_state", namespace=namespace, context=context, start_parameter_services=False)
        latest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE if realtime else DurabilityPolicy.TRANSIENT_LOCAL)
        self.state_node.create_subscription(State, topics.STATE, self._on_state, latest)
        self.state_executor = SingleThreadedExecutor(context=context)
        self.state_executor.add_node(self.state_node)

    def _on_status(self, msg, info=None):
        if self.status_lock.check("status", sequence_number(info)) or (
                self.num_players is not None and (msg.num_players != self.num_players or msg.mode != self.mode)):
            self.refused_status += 1
            return
        self.status_lock.took("status", sequence_number(info))
        self.received += 1
        self.status = msg
        if msg.state == "diverged" and len(msg.diverged) and self.diverged is None:
            self.diverged = msg.diverged[0]
        if msg.state == "finished" and self.finished_wall is None:
            self.finished_wall = time.perf_counter()
            self.finished_time = time.time()

    def _on_diag(self, msg):
        self.received += 1
        if len(msg.diverged) and self.diverged is None:
            self.diverged = msg.diverged[0]
        i = msg.player - 1
        if 0 <= i < len(self.diagnostics) and (self.diagnostics[i] is None or msg.step >= self.diagnostics[i].step):
            self.diagnostics[i] = msg

    def _on_checkpoint(self, msg):
        i = msg.player - 1
        if 0 <= i < len(self.final) and (self.final[i] is None or msg.step >= self.final[i].step):
            self.final[i] = msg

    def _on_state(self, msg):
        self.received += 1
        if self.state_dim is not None:
            from .graph import message_checks as checks

            if checks.check_state(msg.x, msg.applied_controls, self.state_dim, self.input_total, msg.time) \
                    or msg.step > self.max_step:
                self.refused_states += 1
                return
        if self.first_state is None:
            self.first_state = (msg.step, msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            self.first_state_wall = time.time() - msg.time  # wall time of simulated time 0, about
        if self.state is None or msg.step >= self.state.step:
            self.state = msg
            self.last_state_wall = time.time()

    def spin_for(self, seconds: float) -> None:
        end = time.perf_counter() + seconds
        while True:
            left = end - time.perf_counter()
            if left <= 0:
                break
            self.executor.spin_once(timeout_sec=left)
        self.take_state()

    def take_state(self) -> None:
        for _ in range(10):  # depth 1: one sample at most, and a few wake-ups
            self.state_executor.spin_once(timeout_sec=0.0)

    def close(self):
        for executor, node in ((self.executor, self.node), (self.state_executor, self.state_node)):
            executor.remove_node(node)
            executor.shutdown()
            node.destroy_node()


def compact_progress(monitor: Monitor, ideal, duration: float) -> str:
    """The terminal's one line: simulated time, rate, ETA, the worst player's delta and weight error."""
    status, state = monitor.status, monitor.state
    t = state.time if state is not None else (status.time if status is not None else 0.0)
    elapsed = time.time() - monitor.first_state_wall if monitor.first_state is not None else 0.0
    deltas = [d.bellman_error if d is not None else None for d in monitor.diagnostics]
    errors = [np.abs(np.asarray(d.critic_weights) - ideal[i]).max() if d is not None and ideal[i] is not None else None
              for i, d in enumerate(monitor.diagnostics)]
    extra = [] if status is None else [status.state]
    if status is not None and status.missing_players:
        extra.append(f"missing {list(status.missing_players)}")
    if status is not None and status.stale_players:
        extra.append(f"stale {list(status.stale_players)}")
    late = sum(d.late_steps for d in monitor.diagnostics if d is not None)
    if late:
        extra.append(f"late steps {late}")
    return progress_text(t, duration, elapsed, deltas, errors, "  ".join(extra))


def rejection_report(monitor: Monitor, diagnostics) -> dict:
    """What the nodes refused (graph.message_checks), by node and reason, and the publishers
    they reported beside their sources: from the plant's last state, the coordinator's
    status and each player's final diagnostics."""
    from .graph.message_checks import merge_counts

    by_node = {}
    if monitor.state is not None:
        by_node["plant"] = merge_counts((monitor.state.rejected_reasons, monitor.state.rejected_counts))
    if monitor.status is not None:
        by_node["coordinator"] = merge_counts((monitor.status.rejected_reasons, monitor.status.rejected_counts))
    conflicts = list(monitor.status.source_conflicts) if monitor.status is not None else []
    for i, d in enumerate(diagnostics):
        by_node[f"player_{i + 1}"] = merge_counts((d.rejected_reasons, d.rejected_counts))
        conflicts += [c for c in d.source_conflicts if c not in conflicts]
    if monitor.refused_states or monitor.refused_status:
        by_node["run_game"] = {stream: count for stream, count in
                               (("state", monitor.refused_states), ("status", monitor.refused_status)) if count}
    total = merge_counts(*[(list(c), list(c.values())) for c in by_node.values()])
    return {"rejected": by_node, "rejected_total": total, "source_conflicts": conflicts}


def progress_line(monitor: Monitor, ideal, duration: float) -> str:
    status, state = monitor.status, monitor.state
    t = state.time if state is not None else (status.time if status is not None else 0.0)
    parts = [f"t = {t:7.3f} / {duration:g} s"]
    if status is not None:
        parts.append(status.state)
        if status.missing_players:
            parts.append(f"missing {list(status.missing_players)}")
        if status.stale_players:
            parts.append(f"stale {list(status.stale_players)}")
    for i, diag in enumerate(monitor.diagnostics):
        if diag is None:
            continue
        text = f"P{i + 1}: delta {diag.bellman_error: .2e}"
        if ideal[i] is not None:
            text += f" |Wc-W*| {np.abs(np.asarray(diag.critic_weights) - ideal[i]).max():.2e}"
        if diag.late_steps or diag.lost_messages:
            text += f" late {diag.late_steps} lost {diag.lost_messages}"
        parts.append(text)
    return "  ".join(parts)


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


@dataclass
class Watched:
    """What the watch saw: the monitor's last view, the nodes that failed or lingered, exit codes."""

    monitor: Monitor
    failed: list  # Child, or None for a timeout
    lingering: list  # names of nodes stopped after the run had finished
    interrupted: list  # signals received
    codes: dict  # node name -> exit code


def make_plan(args) -> Plan | int:
    """The run's settings, checked before any process starts, and every node's command; an exit
    code (2) with one line on a bad input."""
    options = _run_options(args)
    options.record = args.record is not False  # the launcher records unless --no-record
    config_path = os.path.abspath(args.config)
    try:
        config = load_params_file(config_path, options.run_overrides())  # fail fast, before any process
        game = config.game.build()
        step_warning = check_graph_learning_step(config, game)  # a learning step the laws cannot take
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
    nodes = [(name, command) for name, command in nodes if name in here]
    discovery = use_discovery(options.hosts)  # the nodes inherit it
    return Plan(args, config, game, options, namespace, record, out_dir, log_dir, nodes, discovery)


def start_and_watch(plan: Plan, marks: dict) -> Watched:
    """Start every node, watch the run until the graph's nodes have exited (or one failed, a
    signal or the timeout came), then stop them all, the recorder last."""
    args, config, game, run_settings = plan.args, plan.config, plan.game, plan.config.run
    N = config.game.num_players
    interrupted = []

    def on_signal(signum, frame):
        interrupted.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    children: list[Child] = []
    failed = []
    lingering = []
    started = time.perf_counter()
    print(f"run_game: {game.name}, {N} players, {run_settings.mode}, {run_settings.duration:g} s "
          f"({run_settings.num_steps} steps of {run_settings.time_step:g} s), namespace {plan.namespace}, {plan.discovery}; "
          f"{'nodes here: ' + ', '.join(name for name, _ in plan.nodes) + '; ' if args.nodes else ''}logs in {plan.log_dir}/",
          flush=True)
    # Every node at once, the plant too: each takes about a second to import and join the
    # graph, and they do it in parallel. Nothing waits on a fixed delay: the plant holds State 0
    # until every expected subscriber of `state` is matched, this launcher among them (its
    # subscriptions are made below, before any node can have started), and the result comes
    # from the coordinator's latched checkpoints, which a late match still receives.
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    monitor = None
    # On a terminal one line updated in place; piped, a line every 0.5 s as before.
    terminal = ProgressLine(period=0.2, enabled=False if args.quiet else None)
    try:
        use_graph_profiles()  # the nodes inherit it, and this launcher's participant uses it
        for name, command in plan.nodes:
            children.append(Child(name, command, plan.log_dir))
        marks["spawned"] = time.time()
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        monitor = Monitor(context, plan.namespace, N, run_settings.mode == "realtime", config)
        marks["monitor"] = time.time()
        from .core.analysis.references import ideal_weights  # scipy: after the nodes have been started

        ideal = ideal_weights(config.game, game)
        last_line = 0.0
        final_line_printed = False
        while not interrupted and not failed:
            # Once finished, look at the processes often: their exits are the run's end.
            monitor.spin_for(0.1 if monitor.finished_wall is None else 0.01)
            # One look at every process per pass, and every decision below from that look: a
            # process that exits while they are made is seen on the next pass, never missed
            # (its exit mark with it).
            exit_codes = {child.name: child.poll() for child in children}
            for child in children:
                code = exit_codes[child.name]
                if code is not None:
                    marks.setdefault(f"exit:{child.name}", time.time())
                if code not in (0, None) and child not in failed:
                    failed.append(child)
            if failed and monitor.diverged is None:
                monitor.spin_for(0.5)  # a node that stopped on a divergence: its word may still be on the way
            if monitor.diverged is not None:  # the run's end: the nodes stop by themselves, with DIVERGED_EXIT
                failed = [c for c in failed if exit_codes[c.name] != DIVERGED_EXIT]
                if monitor.finished_wall is None:
                    monitor.finished_wall = time.perf_counter()
            if failed:
                break
            graph = [c for c in children if c.name not in SERVICE_NODES]
            now = time.perf_counter()
            if monitor.finished_wall is None and all(exit_codes[c.name] == 0 for c in graph):
                marks["graph_exited"] = time.time()  # a `finished` this launcher did not see
                break
            if monitor.finished_wall is not None:
                if not final_line_printed and not args.quiet:
                    if terminal.enabled:
                        terminal.done(compact_progress(monitor, ideal, run_settings.duration))
                    else:
                        print(progress_line(monitor, ideal, run_settings.duration), flush=True)
                final_line_printed = True
                running = [c.name for c in graph if exit_codes[c.name] is None]
                if not running:
                    marks["graph_exited"] = time.time()
                    break
                # The result is complete once the coordinator says finished; a node that hangs
                # in its own teardown afterwards is stopped, with a warning, not a failure.
                if now - monitor.finished_wall > FINISH_GRACE_S:
                    lingering.extend(running)
                    for child in graph:
                        if child.name in running:
                            child.dump_stacks()
                    print(f"run_game: warning: {', '.join(running)} still running {FINISH_GRACE_S:g} s after the "
                          f"run finished; stopping them (their stacks are in {plan.log_dir}/)", file=sys.stderr)
                    break
                continue  # finished: no more progress lines while the nodes exit
            if not args.quiet and terminal.enabled:
                terminal.show(compact_progress(monitor, ideal, run_settings.duration))
            elif not args.quiet and now - last_line >= 0.5:
                last_line = now
                print(progress_line(monitor, ideal, run_settings.duration), flush=True)
            if args.timeout is not None and now - started > args.timeout:
                print(f"run_game: timeout after {args.timeout:g} s", file=sys.stderr)
                failed.append(None)
                break
        if monitor.finished_wall is not None and any(f is None for f in monitor.final):
            monitor.spin_for(0.1)  # what is still on its way (the last checkpoints)
    finally:
        terminal.done()  # a failure or Ctrl-C mid-run: end the line before the messages
        # Graph nodes first (they have finished or are told to), the recorder last.
        codes = {}
        for child in sorted(children, key=lambda c: (c.name in SERVICE_NODES, c.name == "recorder")):
            codes[child.name] = child.stop()
        marks["all_exited"] = time.time()
        if monitor is not None:
            monitor.close()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    for child in failed:
        if child is not None:
            print(f"run_game: node {child.name} failed (exit code {codes.get(child.name)}); end of {child.log_path}:\n{child.tail()}",
                  file=sys.stderr)
    return Watched(monitor, failed, lingering, interrupted, codes)


def outcome(plan: Plan, watched: Watched, marks: dict, command_wall: float) -> int:
    """What the run came to, said once: DIVERGED, FAILED (unfinished) or the result table;
    --json in every case. Returns the exit code."""
    args, run_settings = plan.args, plan.config.run
    monitor, failed, interrupted = watched.monitor, watched.failed, watched.interrupted
    if plan.record:
        print(f"run_game: recorded to {plan.out_dir}")
    diagnostics = [f if f is not None else d for f, d in zip(monitor.final, monitor.diagnostics)]
    state = monitor.state
    diverged = None if monitor.diverged is None else Divergence(
        monitor.diverged.time, f"{monitor.diverged.node}: {monitor.diverged.what}", monitor.diverged.value, monitor.diverged.bound)
    if any(d is None for d in diagnostics) or state is None:
        if diverged is not None:  # it diverged before every player had reported a learning state
            print(f"run_game: DIVERGED: {diverged.line()}", file=sys.stderr)
            if args.json:
                write_json({"diverged": diverged.as_dict(), "players": None}, args.json)
        else:
            print("run_game: no result (the graph did not run)", file=sys.stderr)
        return 130 if interrupted else 1
    summary = _summary(plan, monitor, diagnostics, diverged, marks, command_wall)
    if diverged is not None:
        # An outcome, not a result: the one line, then what there is under a heading that says so.
        print(f"run_game: DIVERGED: {diverged.line()}", file=sys.stderr, flush=True)
        print(f"DIVERGED at t = {diverged.time:.6g} s: each player's last learning state before the run stopped "
              "(not a result)")
        print(format_table(summary), flush=True)
        if args.json:
            write_json(summary, args.json)
        return 130 if interrupted else 1
    if failed or interrupted:  # an unfinished run: no table of it; --json says finished false
        why = "interrupted" if interrupted else ", ".join(
            "timed out" if child is None else f"{child.name} exited with code {watched.codes.get(child.name)}" for child in failed)
        print(f"run_game: FAILED: the run did not finish ({why}) at t = {state.time:.6g} s of {run_settings.duration:g} s; "
              "its last learning states are in --json, not a result", file=sys.stderr)
        if args.json:
            write_json({**summary, "finished": False}, args.json)
        return 130 if interrupted else 1
    print(format_table(summary))
    _warnings(summary, diagnostics, run_settings, [p.identifier.input_gain_tolerance for p in plan.config.players])
    if args.json:
        write_json(summary, args.json)
    return 1 if any(code not in (0, None) for name, code in watched.codes.items()
                    if name != "recorder" and name not in watched.lingering) else 0


def _summary(plan: Plan, monitor: Monitor, diagnostics, diverged, marks: dict, command_wall: float) -> dict:
    """The table's and --json's content (the schema of simulate --json, plus the graph's own)."""
    config, state, N, p = plan.config, monitor.state, plan.config.game.num_players, plan.config.game.basis_size
    critic = np.array([np.asarray(d.critic_weights) for d in diagnostics]).reshape(N, p)
    actor = np.array([np.asarray(d.actor_weights) for d in diagnostics]).reshape(N, p)
    # Wall time on the plant's clock (header stamps) from the first state this launcher saw
    # to the last, scaled to all steps (it samples the state, it does not take every one).
    last_stamp = state.header.stamp.sec + 1e-9 * state.header.stamp.nanosec
    first_step, first_stamp = monitor.first_state
    wall = (last_stamp - first_stamp) * state.step / (state.step - first_step) if state.step > first_step else 0.0
    # Start-up: the command to State 0 (its stamp, from the first state seen and the step
    # rate); shut-down: the last state to the last node process's exit (recorder included).
    first_state_stamp = first_stamp - (wall / state.step * first_step if state.step else 0.0)
    startup_s = first_state_stamp - command_wall
    shutdown_s = marks["all_exited"] - last_stamp
    if os.environ.get("NASH_CL_TIMELINE"):
        events = {"command": command_wall, **marks, "first_state": first_state_stamp, "last_state": last_stamp}
        if monitor.finished_wall is not None:
            events["finished_seen"] = monitor.finished_time
        print("run_game timeline: " + ", ".join(f"{k} {v - command_wall:+.3f}" for k, v in sorted(events.items(), key=lambda kv: kv[1])),
              file=sys.stderr)
    return summarize(
        config, plan.game, critic, actor, np.asarray(state.x), state.time, int(state.step), wall,
        cx=[d.cx for d in diagnostics],
        theta_hat=[np.asarray(d.theta_hat) if len(d.theta_hat) else None for d in diagnostics],
        input_gains_hat=[np.asarray(d.input_gains_hat) if d.input_gains_identified and len(d.input_gains_hat) else None
                         for d in diagnostics],
        diverged=diverged, settle_rate=[d.settle_rate for d in diagnostics],
        settled=[d.settled if d.final else None for d in diagnostics],
        extra={
            "mode": config.run.mode,
            "integrator": "euler",
            "namespace": plan.namespace,
            "recording": plan.out_dir if plan.record else None,
            "finished": monitor.finished_wall is not None,
            "learning_steps": [int(d.step) for d in diagnostics],
            "final_results": [bool(d.final) for d in diagnostics],  # each player's own last learning state
            "late_steps": [int(d.late_steps) for d in diagnostics],
            "lost_messages": [int(d.lost_messages) for d in diagnostics],
            "startup_s": round(startup_s, 3),
            "shutdown_s": round(shutdown_s, 3),
            **rejection_report(monitor, diagnostics),
        },
    )


def _warnings(summary: dict, diagnostics, run_settings, gain_tolerances=None) -> None:
    """What a finished run's table needs said beside it: unsettled players, rows that are not
    final, an identifier that did not identify, realtime late steps."""
    warning = unsettled_warning(summary)
    if warning:
        print(f"run_game: warning: {warning}", file=sys.stderr)
    not_final = [i + 1 for i, d in enumerate(diagnostics) if not d.final]
    if not_final:
        print(f"run_game: warning: no final diagnostics of player(s) {not_final}: their rows are their last "
              "checkpoints, from before the end of the run", file=sys.stderr)
    for i, d in enumerate(diagnostics):
        if len(d.theta_hat) and not d.identifier_identified:
            unknowns = len(d.theta_hat) + (len(d.input_gains_hat) if d.input_gains_identified else 0)
            print(f"run_game: warning: player {i + 1}'s identifier stack does not identify theta (rank {d.identifier_rank} of "
                  f"{unknowns}, lambda_min {d.identifier_lambda_min:.2e}); excitation helps", file=sys.stderr)
        if gain_tolerances and len(d.input_gain_mismatch) and max(d.input_gain_mismatch) > gain_tolerances[i]:
            each = ", ".join(f"g_{j + 1} {100 * m:.0f} %" for j, m in enumerate(d.input_gain_mismatch))
            print(f"run_game: warning: player {i + 1}: the recorded response departs from the given input gains ({each} "
                  "off): check g_i (a mass, a sign, the joints' order), or set identifier.identify_inputs: true", file=sys.stderr)
    if run_settings.mode == "realtime":
        ticks = run_settings.learning_every  # control ticks per learning step (run.learning_rate)
        print("late steps " + ", ".join(f"P{i + 1} {d.late_steps}/{d.step * ticks}" for i, d in enumerate(diagnostics))
              + "; lost messages " + ", ".join(f"P{i + 1} {d.lost_messages}" for i, d in enumerate(diagnostics)))
        worst = max((d.late_steps / (d.step * ticks) for d in diagnostics if d.step), default=0.0)
        if worst > 0.1:
            print(f"run_game: warning: {100 * worst:.0f} % of a player's steps were late; this machine does not "
                  f"sustain {run_settings.rate:g} Hz with this graph: lower it with --control-rate "
                  f"(bench graph prints the highest rate it sustains)", file=sys.stderr)


def run(args) -> int:
    """The whole run: plan it, start and watch it, say what it came to."""
    command_wall = process_start_time()
    marks = {"imported": time.time()}  # wall times of the run's phases (NASH_CL_TIMELINE=1 prints them)
    planned = make_plan(args)
    if isinstance(planned, int):
        return planned
    return outcome(planned, start_and_watch(planned, marks), marks, command_wall)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="run_game.sh", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    code = main()
    # Every node has exited and the table is printed: skip the interpreter's finalisation.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
