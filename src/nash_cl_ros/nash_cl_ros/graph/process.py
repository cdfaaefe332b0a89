"""The one node runner: a process that hosts one node or several on one executor.

Every executable (plant, player, coordinator, recorder, replay, mujoco_robot, robot_bridge)
starts through ``run_node``: the run options and the params file are read, a params file rcl
cannot parse or a bad parameter ends the process with one ``[FATAL]`` line and exit code 2,
SIGINT/SIGTERM only set the stop request (``STOP``), faulthandler is armed, the nodes spin in
one loop (``spin``) and are torn down within a bound (``teardown``).

Several game nodes in one process, from the command line::

    python -m nash_cl_ros.graph.process NODE [NODE ...] [RUN OPTIONS] [--ros-args ... --params-file F]
    host NODE [NODE ...] ...          (the same, installed as an executable)

NODE is ``plant``, ``coordinator`` or ``player:I`` (I = 1..N), each at most once, e.g.
``plant coordinator player:1 player:2``. Each node gets its own name (``plant``,
``coordinator``, ``player_I``), the shared namespace (``--namespace`` or ``-r __ns:=``), the
shared ROS arguments and params file, the run options as the parameters its executable takes,
and a player its ``player_index``. RUN OPTIONS are those of every node script (``--duration``,
``--mode``, ``--hosts``, ``--peer-timeout``, ``--record``, ...; ``--help`` lists them). The
process exits with the first non-zero exit code of its nodes, after one line naming the node.

What a hosted node may have, all optional: ``finisher`` (lifecycle.Finisher: the loop ends
once every node is done; without one a node runs until the stop request), ``prefers_batch``
(a node without a finisher that wants SCHED_BATCH), ``spin_timeout`` (s, how late the loop may
look at ``after_spin`` and the stop), ``after_spin()`` (work between spins),
``on_stop(spin_once, stop)`` (last work with the executor still up: a recorder's drain, a
bridge's zero command) and, hosted alone, ``make_executor()``.
"""
from __future__ import annotations

import gc
import os
import sys
import time

from ..core.errors import ConfigError
from .lifecycle import StopRequest, batch_scheduling, make_executor
from .params import _params_file_problem

STOP = StopRequest()  # the process's one stop request (signals are per process)
SPIN_TIMEOUT_S = 0.2  # bounds how late `done` or a stop is noticed; messages dispatch at once
HOSTED = ("plant", "coordinator", "player")
SERVICE_DRAIN_S = 0.3  # hosted beside the game's nodes, a robot and a bridge finish their last messages


def _fatal(name: str, text: str) -> None:
    print(f"[FATAL] [{time.time():.9f}] [{name}]: {text}", file=sys.stderr, flush=True)


def _rcl_reason(exc) -> str:
    """rcl's error text without its C source locations (', at /path/file.c:123')."""
    import re

    text = str(exc).replace("failed to initialize rcl: ", "")
    return re.sub(r", at [^,]*\.c:\d+", "", text).strip()


def _params_files(argv) -> list:
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == "--params-file"]


def _init(argv, name: str, context=None) -> bool:
    """rclpy.init with ``argv``; False after the one-line error for what rcl refused."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions

    with _rcl_log_held() as held:
        try:
            rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.UnknownROSArgsError as exc:
            held.drop_rcl()
            _fatal(name, f"unknown arguments {_rcl_reason(exc)} (run options: --help)")
            return False
        except _rclpy.RCLError as exc:  # rcl's own YAML parser refused the params file
            held.drop_rcl()
            _fatal(name, f"bad params file: {_rcl_reason(exc)}")
            return False
    return True


class _rcl_log_held:
    """What rcl writes to stderr during rclpy.init, held back: on a refusal its own
    "[ERROR] [rcl]: Failed to parse ..." line would be a second line beside the one [FATAL]
    line that says the same; anything else is written out as it came."""

    def __enter__(self):
        import tempfile

        sys.stderr.flush()
        self._saved = os.dup(2)
        self._file = tempfile.TemporaryFile()
        os.dup2(self._file.fileno(), 2)
        self._drop = False
        return self

    def drop_rcl(self):
        self._restore()
        self._drop = True

    def _restore(self):
        if self._saved is not None:
            sys.stderr.flush()
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._saved = None

    def __exit__(self, *exc_info):
        self._restore()
        self._file.seek(0)
        lines = self._file.read().decode(errors="replace").splitlines(keepends=True)
        self._file.close()
        kept = [line for line in lines if not (self._drop and "] [rcl]: " in line)]
        if kept:
            sys.stderr.write("".join(kept))
            sys.stderr.flush()
        return False


def check_params_files(argv, name: str, rcl: bool = False) -> bool:
    """The params files of ``argv``; False after the one-line error. What rcl would refuse
    with a traceback is named first (params._params_file_problem); with ``rcl``, rcl's own
    parser reads them too, in a scratch context (for a node that stores the file without
    loading it, the recorder; for the others rclpy.init is that check)."""
    from rclpy.context import Context

    problem = _params_file_problem(argv)
    if problem:
        _fatal(name, f"bad params file {problem}")
        return False
    files = _params_files(argv)
    if not files or not rcl:
        return True
    scratch = Context()
    if not _init([argv[0], "--ros-args", *[w for f in files for w in ("--params-file", f)]], name, scratch):
        return False
    scratch.try_shutdown()
    return True


def _take_errors_tolerated(finishers) -> bool:
    return bool(finishers) and all(f is not None and f.on_take_error is not None for f in finishers)


def spin(nodes, stop: StopRequest = STOP, executor=None) -> int:
    """Spin ``nodes`` on one executor until every one is done, one fails (a non-zero code) or
    a stop is requested; then each node's ``on_stop``. Returns the first non-zero code."""
    context = nodes[0].context
    finishers = [getattr(node, "finisher", None) for node in nodes]
    # Lockstep throughput over latency, but only if no hosted node is a realtime one.
    if all(f.lockstep if f is not None else getattr(n, "prefers_batch", False) for n, f in zip(nodes, finishers)):
        batch_scheduling()
    if executor is None:
        alone = len(nodes) == 1 and hasattr(nodes[0], "make_executor")
        executor = nodes[0].make_executor() if alone else make_executor(context)
    for node in nodes:
        executor.add_node(node)
    timeout = min(getattr(node, "spin_timeout", SPIN_TIMEOUT_S) for node in nodes)
    between = [node.after_spin for node in nodes if hasattr(node, "after_spin")]
    # A take error cannot be told apart by node: tolerated only if every hosted node does
    # (realtime ones), counted by the first.
    tolerant = _take_errors_tolerated(finishers)

    def failed():
        return next(((n, f) for n, f in zip(nodes, finishers) if f is not None and f.done and f.code), None)

    def all_done():
        # The game's nodes (those with a finisher) all done; a node without one (a robot, a
        # bridge hosted beside them) serves them and stops with them. Alone, it runs until the
        # stop request.
        present = [f for f in finishers if f is not None]
        return bool(present) and all(f.done for f in present)

    # What exists once the nodes are built lives as long as the process: out of the
    # collector's sight, a full collection walks only what the run allocates since (shorter
    # pauses in a realtime loop; bench realtime measured 2-5 % of the samples late at 500 Hz in
    # one process without it, 2.1-2.3 % with it).
    gc.collect()
    gc.freeze()
    try:
        # A spin_once loop, not spin_until_future_complete: the EventsExecutor of Jazzy does
        # not wake for an rclpy Future and spins hot.
        profile = os.environ.get("NASH_CL_PROFILE")
        if profile:  # development aid: NASH_CL_PROFILE=DIR writes DIR/<node>.prof
            import cProfile

            profiler = cProfile.Profile()
            profiler.enable()
        try:
            while not all_done() and failed() is None and not stop.requested and context.ok():
                try:
                    executor.spin_once(timeout_sec=timeout)
                except RuntimeError as exc:
                    if not tolerant or not context.ok():
                        raise
                    first = finishers[0]
                    first.take_errors += 1
                    first.on_take_error()
                    if first.take_errors <= 3:
                        nodes[0].get_logger().warning(f"a message could not be taken ({exc}); counted as lost")
                for work in between:
                    work()
        except Exception:
            # A context shut down from outside (another owner of it) under a running
            # callback or wait: whatever that raises is the end of a stop, not a failure.
            if context.ok():
                raise
        if all_done() and not all(finishers) and context.ok():
            # The game's nodes are done; the nodes that serve them (a robot, a bridge) still
            # take what is on its way (the robot's step on the last command, the bridge's last
            # state), as they would in processes of their own until the launcher stops them.
            end = time.monotonic() + SERVICE_DRAIN_S
            while time.monotonic() < end and not stop.requested:
                executor.spin_once(timeout_sec=0.02)
        if profile:
            profiler.disable()
            profiler.dump_stats(os.path.join(profile, "+".join(node.get_name() for node in nodes) + ".prof"))
        for node in nodes:
            if hasattr(node, "on_stop") and context.ok():
                node.on_stop(lambda seconds: executor.spin_once(timeout_sec=seconds), stop)
    finally:
        for node in nodes:
            executor.remove_node(node)
        if hasattr(executor, "shutdown"):
            executor.shutdown()
    culprit = failed()
    if culprit is None:
        return 0
    node, finisher = culprit
    if len(nodes) > 1:
        node.get_logger().error(f"{node.get_name()} ended with exit code {finisher.code}; the process stops its other "
                                f"{len(nodes) - 1} node(s)")
    return finisher.code


def host(factories, discovery: str = "", errors=(), passthrough=()) -> int:
    """After rclpy.init: build the nodes (``factories``: (name, factory) pairs), spin them,
    tear them down. An exception of ``errors`` is one [FATAL] line with its text and exit code
    2, any other ConfigError one [FATAL] "bad parameter" line and 2; one of ``passthrough``
    goes to the caller, after the teardown."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from .teardown import shut_down

    nodes = []
    code = 1  # an unexpected exception on its way out
    name = factories[0][0]
    try:
        for name, factory in factories:
            node = factory()
            nodes.append(node)
            node.get_logger().info(f"{discovery}; namespace {node.get_namespace()}")
        code = spin(nodes)
    except passthrough:
        code = 2
        raise
    except errors as exc:
        rclpy.logging.get_logger(name).fatal(str(exc))
        code = 2
    except ConfigError as exc:
        rclpy.logging.get_logger(getattr(exc, "logger_name", None) or name).fatal(f"bad parameter {exc}")
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        shut_down(nodes, code)
    return code


def run_in_process(factories, argv, discovery: str = "", errors=(), passthrough=()) -> int:
    """rclpy.init with ``argv``, STOP on SIGINT/SIGTERM (the previous handlers back at the
    end), ``host``; the exit code. For a command that runs a node inside its own process."""
    import signal

    STOP.requested = STOP.hurry = False
    if not _init(argv, factories[0][0]):
        return 2
    previous = {sig: signal.signal(sig, STOP) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return host(factories, discovery, errors, passthrough)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _start(args, name: str, extra=None):
    """The run options and the argv for rcl; the Fast DDS profiles, the discovery range and
    faulthandler set up, before rclpy starts. argparse exits 2 with its usage on a bad option."""
    import faulthandler
    import signal

    from .dds import use_discovery, use_graph_profiles
    from .run_options import parse_node_argv

    use_graph_profiles()
    argv, options = parse_node_argv(list(sys.argv if args is None else args), name, extra)
    discovery = use_discovery(options.hosts)
    # SIGUSR1 dumps every thread's Python stack into the node's log: the launcher sends it to
    # a node that does not exit after the run finished, before stopping it.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    faulthandler.enable(all_threads=True)  # a crash (SIGSEGV, SIGABRT) leaves the stacks there too
    return argv, options, discovery


def _exit(code: int):
    # Everything is published, acknowledged and torn down: skip the interpreter's own
    # finalisation of rclpy, numpy and the modules (about 0.3 s of every node's exit here).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run_node(factory, args=None, name: str = "nash_cl", extra=None, rewrite_argv=None, errors=()) -> int:
    """The process of one node: ``factory()`` builds it from the process-wide ROS arguments.

    ``extra(parser)`` adds the node's own options; ``rewrite_argv(argv, options)`` changes the
    argv for rcl (the recorder stores its params file instead of loading it; the file is
    checked all the same). Never returns: the process exits with the node's code.
    """
    argv, options, discovery = _start(args, name, extra)
    if not check_params_files(argv, name, rcl=rewrite_argv is not None):
        _exit(2)
    if rewrite_argv is not None:
        argv = rewrite_argv(argv, options)
    _exit(run_in_process([(name, factory)], argv, discovery, errors))


def _hosted_nodes(words, parser, kinds=HOSTED) -> list:
    """``plant coordinator player:1`` -> [("plant", None), ("coordinator", None), ("player", 1)]."""
    nodes = []
    for word in words:
        kind, _, index = word.partition(":")
        if kind not in kinds or (kind == "player") != bool(index):
            parser.error(f"node {word!r}: must be {', '.join(k for k in kinds if k != 'player')} or player:I")
        if index and not (index.isdigit() and int(index) >= 1):
            parser.error(f"node {word!r}: I must be a player number 1, 2, ...")
        entry = (kind, int(index) if index else None)
        if entry in nodes:
            parser.error(f"node {word!r} is given twice")
        nodes.append(entry)
    return nodes


def main(args=None, classes=None, root_namespace=(), prog="host") -> int:
    """Several game nodes in one process (see the module's docstring for the arguments).
    ``classes``: kind -> node class (or factory taking the node's keywords, and the process's
    argv first), for an entry that hosts more kinds (launch.host: the robot and the bridge);
    kinds in ``root_namespace`` are put in the root namespace (a robot, like a ros2_control one)."""
    if classes is None:
        from .coordinator_node import CoordinatorNode
        from .plant_node import PlantNode
        from .player_node import PlayerNode

        classes = {"plant": PlantNode, "coordinator": CoordinatorNode, "player": PlayerNode}
    chosen = []

    def nodes_argument(parser):
        parser.usage = "%(prog)s NODE [NODE ...] [run options] [--ros-args ... --params-file F]"
        parser.add_argument("nodes", nargs="+", metavar="NODE", help="plant, coordinator or player:I, each at most once")
        chosen.append(parser)

    argv, options, discovery = _start(args, prog, nodes_argument)
    hosted = _hosted_nodes(options.extras.nodes, chosen[0], tuple(classes))
    if not check_params_files(argv, prog):
        _exit(2)

    def factory(kind, index):
        name = kind if index is None else f"player_{index}"
        own = ["-p", f"player_index:={index}"] if index is not None else []
        namespace = ["-r", "__ns:=/"] if kind in root_namespace else options.namespace_args()
        # The namespace first: rcl applies the first matching remap.
        cli_args = ["--ros-args", *namespace, *options.ros_args, *options.parameter_args(kind), *own]
        return name, lambda: classes[kind](node_name=name, cli_args=cli_args, use_global_arguments=False)

    _exit(run_in_process([factory(kind, index) for kind, index in hosted], argv, discovery))


if __name__ == "__main__":
    from nash_cl_ros.graph.process import main as _main

    _main()
