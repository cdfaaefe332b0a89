"""plant: simulates x' = f(x) + sum_i g_i(x) u_i and publishes the state and /clock.

lockstep: publishes State k, advances to k+1 only once Control k of every player has
arrived (explicit Euler, core.runs.agents.PlantAgent), so the run is deterministic. k counts
samples: with run.sample_period S x run.time_step the plant holds Control k over the period
and takes S Euler steps of run.time_step, run.num_samples samples in all.
realtime: a timer at run.control_rate (default 1 / run.sample_period: a sample per tick)
advances one sample period with the latest control of each player (zero for one never heard
from), taking first every control that has arrived, dispatched by the executor or not
(graph.messages.take_pending). A sample is late for player i when the plant takes it still
holding that player's control for a state older than the one before (the control of state k
had not arrived before state k + 1): counted in State.late_by_player, and in late_samples
when any player was late. /clock is published in lockstep, in realtime only with
``publish_clock`` (no node of the graph reads it there).

The plant holds back State 0 until ``expected_subscribers`` subscriptions of ``state`` are
matched (from the game: players, the coordinator where it takes the state, the recorder with
``record``, plus ``extra_subscribers``), so that nothing downstream misses step 0; it says
what it waits for every few seconds and gives up after ``peer_timeout``.
Leave the plant out when a real robot (or robot_bridge) publishes ``state``.
"""
from __future__ import annotations

import time

import numpy as np
from nash_cl_msgs.msg import Control, GameStatus, State
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from . import topics
from ..core.runs.agents import PlantAgent
from ..core.runs.divergence import DivergedError, RunBounds
from . import message_checks as checks
from .input_guard import InputGuard
from .latency import LateSamples
from .lifecycle import DIVERGED_EXIT, PEER_TIMEOUT_EXIT, Finisher, PeerWait
from .messages import doubles, now_ns, stamp, subscribe_with_info, take_pending
from .process import run_node
from .params import declare_game_config, declare_node_parameter, declare_peer_wait, warn_unused_overrides


DIVERGED_WAIT_S = 5.0  # after its state left its bound, the plant waits this long for "diverged"


class PlantNode(Node):
    def __init__(self, node_name: str = "plant", **kwargs):
        # kwargs as rclpy's Node takes them (namespace, cli_args, parameter_overrides,
        # use_global_arguments): graph.process hosts several nodes in one process that way.
        super().__init__(node_name, **kwargs)
        self.config = declare_game_config(self)
        game = self.config.game
        self.num_players = game.num_players
        self.realtime = self.config.run.mode == "realtime"
        # Who takes `state`, from the game: the players, the coordinator where it does
        # (topics.coordinator_takes_state), the recorder if one takes part (--record), and any
        # extra (--extra-subscribers).
        self.subscriber_names = [f"player_{i + 1}" for i in range(self.num_players)]
        if topics.coordinator_takes_state(self.realtime, self.num_players):
            self.subscriber_names.append("coordinator")
        if declare_node_parameter(self, "record", False, "A recorder takes part: wait for it too (--record).", read_only=True):
            self.subscriber_names.append("recorder")
        extra = declare_node_parameter(
            self, "extra_subscribers", 0, "Subscribers of `state` beyond the game's own (monitors, other nodes) to wait for.",
            0, 10000)
        self.expected_subscribers = declare_node_parameter(
            self, "expected_subscribers", len(self.subscriber_names) + extra,
            "Subscriptions of `state` to be matched before step 0 is published (default: the game's players, the "
            "coordinator in a one-player lockstep game, the recorder with record, plus extra_subscribers).",
            0, 10000,
        )
        self.peer_timeout, self.peer_report = declare_peer_wait(self)
        self.frame_id = game.name
        run = self.config.run
        self.plant = PlantAgent(game.build(), run.initial_state, run.time_step, run.measurement_noise, run.noise_seed,
                                RunBounds.of(self.config), substeps=run.substeps)
        self.input_dims = game.input_dims
        self.num_steps = run.num_samples  # the plant's steps are samples (run.sample_period)
        self.finish_requested = False
        self.controls = [None] * self.num_players
        self.received = 0
        self.lost_controls = 0
        self.guard = InputGuard(self)
        self.jump_gates = {}  # streams waiting for a step jump to be confirmed (graph.message_checks)
        self.max_step_jump = declare_node_parameter(
            self, "max_step_jump", checks.DEFAULT_MAX_STEP_JUMP,
            "Realtime: a control more than this many steps past the newest one of its player is refused.", 1, 2 ** 62)
        self.control_steps = [None] * self.num_players  # realtime: step of each player's latest control
        self.finisher = Finisher(self, lockstep=not self.realtime, on_take_error=(lambda: None) if self.realtime else None)
        self.clock = self.get_clock()
        self.state_pub = self.create_publisher(State, topics.STATE, topics.hot_qos(self.realtime))
        publish_clock = declare_node_parameter(
            self, "publish_clock", not self.realtime,
            "Publish /clock with the simulated time (default: in lockstep only).", read_only=True)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS) if publish_clock else None
        self.late = LateSamples(self.num_players)
        self.state_msg = State()
        self.state_msg.header.frame_id = self.frame_id
        self.clock_msg = Clock()
        self.control_sub = subscribe_with_info(
            self, Control, topics.CONTROL, self._on_control,
            topics.realtime_reader_qos(self.num_players) if self.realtime else topics.LOCKSTEP_QOS)
        subscribe_with_info(self, GameStatus, topics.STATUS, self._on_status, topics.MONITOR_QOS)
        self.started = False
        self._seen_waiting = set()  # the subscribers' node names seen while waiting to start
        self.diverged = None  # the core.runs.divergence.Divergence of the state, once it left its bound
        self.diverged_wall = None
        # Made here, not in the callback that finds a divergence (entities made inside a callback
        # change the executor's wait set under it): idle until then.
        self.create_timer(0.5, self._check_diverged_wait)
        # Start-up only: poll the match count (10 ms, wall clock); the hot path has no timer.
        self._wait_timer = self.create_timer(0.01, self._try_start)
        self.peer_wait = PeerWait(self, self._awaited, self.peer_timeout, lambda: self.finisher.finish(PEER_TIMEOUT_EXIT),
                                  self.peer_report, self.peer_report)
        self.guard.watch(topics.CONTROL, {f"player_{i + 1}" for i in range(self.num_players)})
        self.guard.watch(topics.STATUS, {"coordinator"}, single=True)
        warn_unused_overrides(self)
        self.get_logger().info(
            f"{self.config.run.mode} plant of {game.name}: {self.num_steps} steps of {self.config.run.period} s"
            + (f" ({run.substeps} Euler steps of {run.time_step:g} s each)" if run.substeps > 1 else "") + "; "
            f"waiting for {self.expected_subscribers} subscribers of {self.state_pub.topic_name}"
        )

    def _awaited(self):
        """What the plant still waits for (PeerWait), or None once it has started."""
        if self.started:
            return None
        topic = self.state_pub.topic_name
        matched = self.state_pub.get_subscription_count()
        try:
            seen = [info.node_name for info in self.get_subscriptions_info_by_topic(topic)]
        except Exception:  # noqa: BLE001 - a graph query during shutdown
            seen = []
        self._seen_waiting.update(seen)
        # A peer that was matched and left (its own wait gave up first) is named as gone, not
        # as never seen: "not seen: player_1" of a player that was there misleads.
        gone = [name for name in self.subscriber_names if name not in seen and name in self._seen_waiting]
        absent = [name for name in self.subscriber_names if name not in seen and name not in self._seen_waiting]
        notes = ([f"not seen: {', '.join(absent)}"] if absent else []) + ([f"seen, then gone: {', '.join(gone)}"] if gone else [])
        return (f"{self.expected_subscribers} subscribers of {topic}, {matched} matched"
                + (f" ({'; '.join(notes)})" if notes else ""))

    def _try_start(self):
        if self.state_pub.get_subscription_count() < self.expected_subscribers:
            return
        self._wait_timer.cancel()
        self.destroy_timer(self._wait_timer)
        self.started = True
        self.started_wall = time.perf_counter()
        self._publish_state()
        if self.realtime:
            self.controls = [np.zeros(m) for m in self.input_dims]
            self.create_timer(1.0 / self.config.run.rate, self._on_tick)

    def _publish_state(self):
        t = self.plant.time
        msg = self.state_msg  # reused: filling fields costs about half of building a State (bench messages)
        stamp(msg.header, self.clock)
        msg.step = self.plant.step
        msg.time = t
        msg.x = doubles(self.plant.measured)  # the state plus the measurement noise, if any
        msg.applied_controls = doubles(self.plant.applied)
        if self.guard.rejections.counts:
            self.guard.fill(msg, conflicts=False)
        if self.realtime:
            msg.late_samples = self.late.total
            msg.late_by_player = self.late.by_player
        self.state_pub.publish(msg)
        if self.clock_pub is not None:
            seconds = int(t)
            self.clock_msg.clock.sec, self.clock_msg.clock.nanosec = seconds, int(round((t - seconds) * 1e9)) % 1000000000
            self.clock_pub.publish(self.clock_msg)

    def _on_control(self, msg: Control, info=None):
        # Checked before use: player number, size, finite values (a non-finite control is
        # never applied), stamp, a step that fits the plant's own, and in lockstep the
        # publication sequence of that player's writer.
        i = msg.player - 1
        reason = checks.check_player(msg.player, self.num_players)
        locked = reason is None and not self.realtime
        if locked and not self.guard.from_source(topics.CONTROL, info, msg.player):
            return
        if reason is None:
            reason = checks.check_vector(msg.u, self.input_dims[i]) or checks.check_stamp(
                msg.header.stamp.sec, msg.header.stamp.nanosec, now_ns(self.clock))
        if reason is None:
            if self.realtime:
                if checks.check_realtime_step(msg.step, self.control_steps[i], self.max_step_jump, self.jump_gates, i):
                    reason = checks.STEP_JUMP
            elif checks.check_lockstep_step(msg.step, self.plant.step):
                reason = checks.STEP_OUT_OF_WINDOW
        if reason:
            self.guard.reject(reason, "control", f"player {msg.player}, step {msg.step}, {len(msg.u)} values")
            return
        if locked:
            self.guard.source_took(topics.CONTROL, info, msg.player)
        if self.realtime:
            if self.control_steps[i] is None or msg.step >= self.control_steps[i]:
                self.controls[i] = np.array(msg.u)
                self.control_steps[i] = msg.step
            return
        if msg.step != self.plant.step or not self.started:
            return  # an old sample (transient-local history), not this step's
        if self.controls[i] is None:
            self.received += 1
        elif not np.array_equal(self.controls[i], msg.u):  # a second, different Control k of player i
            self.guard.reject(checks.DUPLICATE_CONFLICT, "control", f"player {msg.player}, step {msg.step}")
            return
        self.controls[i] = np.array(msg.u)
        if self.received == self.num_players and self.plant.step < self.num_steps and self.diverged is None:
            self._advance()
            self.controls = [None] * self.num_players
            self.received = 0
            if self.finish_requested and self.plant.step >= self.num_steps:
                self._finish()

    def _on_tick(self):
        if self.diverged is None:
            for msg, info in take_pending(self.control_sub):  # the controls that arrived before this tick
                self._on_control(msg, info)
            self.late.take(self.plant.step, self.control_steps)
            self._advance()

    def _advance(self):
        """One step and its State. A state beyond run.state_bound is still published (the players
        see it, and the one that takes it says "diverged" through the coordinator), then the plant
        steps no more and waits for the coordinator's "diverged", DIVERGED_WAIT_S at most."""
        try:
            self.plant.advance(self.controls)
        except DivergedError as exc:
            self.diverged = exc.divergence
            self.get_logger().error(f"DIVERGED: {exc.divergence.line()}")
            self.diverged_wall = time.monotonic()
        self._publish_state()

    def _check_diverged_wait(self):
        if self.diverged is not None and time.monotonic() - self.diverged_wall >= DIVERGED_WAIT_S:
            self.get_logger().error(f"no \"diverged\" from the coordinator within {DIVERGED_WAIT_S:g} s; stopping")
            self.finisher.finish(DIVERGED_EXIT, [self.state_pub])

    def _on_status(self, msg: GameStatus, info=None):
        if not self.guard.from_source(topics.STATUS, info):  # the coordinator's status only
            return
        if msg.num_players != self.num_players or msg.mode != self.config.run.mode:
            self.guard.reject(checks.WRONG_SIZE, "status", f"{msg.num_players} players, mode {msg.mode!r}")
            return
        self.guard.source_took(topics.STATUS, info)
        if msg.state not in ("finished", "diverged") or self.finisher.done:
            return
        if msg.state == "diverged":
            self.get_logger().error(f"stopping at step {self.plant.step}: the run diverged"
                                    + (f" ({msg.diverged[0].node}: {msg.diverged[0].what})" if len(msg.diverged) else ""))
            self.finisher.finish(DIVERGED_EXIT, [self.state_pub])
            return
        # Lockstep: "finished" means every player has sent every control, but the last ones
        # may still be on their way here; the last state goes out before the plant stops.
        if not self.realtime and self.started and self.plant.step < self.num_steps:
            self.finish_requested = True
            return
        self._finish()

    def _finish(self):
        wall = time.perf_counter() - self.started_wall if self.started else 0.0
        self.get_logger().info(
            f"finished at step {self.plant.step}, x = {np.round(self.plant.state, 6).tolist()}; "
            f"refused controls {self.guard.rejections.counts or 'none'}; "
            + (f"late samples {self.late.total}/{self.late.taken} (by player {self.late.by_player}); " if self.realtime else "")
            + f"{wall:.3f} s wall, {1e6 * wall / max(self.plant.step, 1):.1f} us/step"
        )
        self.finisher.finish(0, [self.state_pub])


def main(args=None):
    run_node(PlantNode, args, "plant")


if __name__ == "__main__":
    main()
