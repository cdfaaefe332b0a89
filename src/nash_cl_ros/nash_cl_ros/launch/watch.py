"""The watch of a running game: ``Monitor``, the launcher's own rclpy node (status, diagnostics,
checkpoints and the newest state, each checked before it is believed), and ``start_and_watch``,
the loop that starts every node, shows the progress line, decides when the run has ended (or
failed, or was interrupted) and stops the nodes, the recorder last.
"""
from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass

from ..core.results.progress import ProgressLine
from ..graph.dds import use_graph_profiles
from ..graph.message_checks import SequenceLock
from ..graph.lifecycle import DIVERGED_EXIT
from ..graph.messages import sequence_number, subscribe_with_info
from ..graph.supervisor import ChildProcess
from .plan import SERVICE_NODES, Plan
from .progress import compact_progress, progress_line

FINISH_GRACE_S = 10.0  # wall seconds a node may take to exit by itself after "finished"
FINAL_STATE_WAIT_S = 3.0  # wall seconds to wait after "finished" for a first state from a robot bridge still running


class Monitor:
    """The launcher's view of the graph: latest status, diagnostics per player, state."""

    def __init__(self, context, namespace: str, num_players: int, realtime: bool, config=None):
        from nash_cl_msgs.msg import GameStatus, LearningDiagnostics, State
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from ..graph import topics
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
        # Lockstep: the plant's steps, 0 .. num_samples. Realtime: a span from the first state
        # taken, as a robot bridge numbers its states from its own start, which can be long
        # before the game's (a robot does not wait for the players; a short run on a loaded
        # machine began past any bound counted from 0, and every state was refused).
        self.max_step = None if config is None or realtime else config.run.num_samples
        self.step_span = 2 * int(config.run.duration * config.run.rate) + 1000 if config is not None and realtime else None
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
            from ..graph import message_checks as checks

            if checks.check_state(msg.x, msg.applied_controls, self.state_dim, self.input_total, msg.time) \
                    or (self.max_step is not None and msg.step > self.max_step):
                self.refused_states += 1
                return
        if self.first_state is None:
            if self.step_span is not None:
                self.max_step = msg.step + self.step_span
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


@dataclass
class Watched:
    """What the watch saw: the monitor's last view, the nodes that failed or lingered, exit codes."""

    monitor: Monitor
    failed: list  # ChildProcess, or None for a timeout
    lingering: list  # names of nodes stopped after the run had finished
    interrupted: list  # signals received
    codes: dict  # node name -> exit code


def start_and_watch(plan: Plan, marks: dict) -> Watched:
    """Start every node, watch the run until the graph's nodes have exited (or one failed, a
    signal or the timeout came), then stop them all, the recorder last."""
    args, config, game, run_settings = plan.args, plan.config, plan.game, plan.config.run
    N = config.game.num_players
    interrupted = []

    def on_signal(signum, frame):
        interrupted.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    children: list[ChildProcess] = []
    failed = []
    lingering = []
    started = time.perf_counter()
    print(f"run_game: {game.name}, {N} players, {run_settings.mode}, {run_settings.duration:g} s "
          f"({run_settings.num_steps} steps of {run_settings.time_step:g} s"
          + (f", {run_settings.num_samples} samples of {run_settings.period:g} s" if run_settings.substeps > 1 else "")
          + f"), namespace {plan.namespace}, {plan.discovery}; "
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
            # Own session: a Ctrl-C in the terminal reaches the launcher only, which then
            # stops the nodes in order (the recorder last, so that it records the end).
            children.append(ChildProcess(name, command, plan.log_dir / f"{name}.log", own_session=True))
        marks["spawned"] = time.time()
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        monitor = Monitor(context, plan.namespace, N, run_settings.mode == "realtime", config)
        marks["monitor"] = time.time()
        from ..core.analysis.references import ideal_weights  # scipy: after the nodes have been started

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
        # A robot bridge waits for no reader, so on a loaded machine this watch can be matched
        # to it only after a short run has finished: the newest state it still sends is then
        # the run's last state (not "no result").
        deadline = time.perf_counter() + FINAL_STATE_WAIT_S
        while monitor.finished_wall is not None and monitor.state is None and time.perf_counter() < deadline \
                and any(child.poll() is None for child in children if child.name in SERVICE_NODES):
            monitor.spin_for(0.05)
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
