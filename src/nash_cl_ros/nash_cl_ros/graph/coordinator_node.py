"""coordinator: gathers every player's actor weights W_aj and shares them as one bundle.

lockstep: publishes Bundle k as soon as ActorWeights k of all N players are in; the run is
finished when the last bundle is out and every player's diagnostics of step num_steps have
arrived (with one player, also the plant's State num_steps: only then does it take the
state, see topics.coordinator_takes_state). realtime: a timer at run.learning_rate publishes
the latest weights of each player, when one of them changed (``present``, ``source_steps`` say what each row is); the
run is finished run.duration seconds of ROS time after the first weights a player learned from
a state (it takes no state itself: one process fewer woken at every sample), and the coordinator
exits once every present player's final diagnostics (sent on "finished") are in, or
``final_timeout`` seconds later with a warning naming the player.

Either way it reports missing players (never heard from) and stale ones (silent for more
than ``stale_timeout`` seconds while the game runs) in GameStatus, and keeps the last
LearningDiagnostics of every player, republished on ``checkpoints/player_<i>`` (transient
local, depth 1) so a restarted player can resume from it.
"""
from __future__ import annotations

from array import array

import numpy as np
from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, GameStatus, LearningDiagnostics, State
from rclpy.node import Node

from . import topics
from . import message_checks as checks
from .input_guard import InputGuard
from .lifecycle import DIVERGED_EXIT, PEER_TIMEOUT_EXIT, Finisher, PeerWait
from .messages import doubles, now_ns, stamp, subscribe_with_info
from .process import run_node
from .params import declare_game_config, declare_node_parameter, declare_peer_wait, warn_unused_overrides


class CoordinatorNode(Node):
    def __init__(self, node_name: str = "coordinator", **kwargs):
        # kwargs as rclpy's Node takes them (namespace, cli_args, parameter_overrides,
        # use_global_arguments): graph.process hosts several nodes in one process that way.
        super().__init__(node_name, **kwargs)
        self.config = declare_game_config(self)
        self.stale_timeout = declare_node_parameter(
            self, "stale_timeout", 1.0, "Seconds without weights after which a player is reported stale.", 0.0, 3600.0)
        self.status_period = declare_node_parameter(
            self, "status_period", 0.2, "Seconds between GameStatus messages (wall clock).", 0.001, 60.0)
        self.final_timeout = declare_node_parameter(
            self, "final_timeout", 1.0, "Realtime: seconds to wait after finished for the players' final diagnostics.",
            0.0, 60.0)
        self.peer_timeout, self.peer_report = declare_peer_wait(self)
        game, run = self.config.game, self.config.run
        self.N, self.p, self.n = game.num_players, game.basis_size, game.state_dim
        self.frame_id = game.name
        self.mode = run.mode
        self.realtime = run.mode == "realtime"
        self.h = run.time_step
        self.num_steps = run.num_samples  # the exchange's steps are samples (run.sample_period)
        self.duration_ns = int(run.duration * 1e9)
        self.state = "waiting"
        self.step = 0  # newest plant step seen (lockstep without the state: newest bundle)
        self.last_state_step = -1
        self.started_ns = None
        # Per player: newest weights, their step, when heard (ns, ROS clock), ever heard.
        self.latest = np.zeros((self.N, self.p))
        self.latest_step = np.zeros(self.N, dtype=np.uint64)
        self.heard_ns = [None] * self.N
        self.present = [False] * self.N
        self.joined_step = [None] * self.N  # realtime: the step of each player's first weights
        self.pending: dict = {}  # lockstep: step -> [weights or None] * N, count
        self.next_bundle = 0
        self.checkpoints: dict = {}
        self.checkpoint_dirty = set()
        self.guard = InputGuard(self)
        self.jump_gates = {}  # streams waiting for a step jump to be confirmed (graph.message_checks)
        self.max_step_jump = declare_node_parameter(
            self, "max_step_jump", checks.DEFAULT_MAX_STEP_JUMP,
            "Realtime: weights or a state more than this many steps past the newest taken are refused.", 1, 2 ** 62)
        self.finisher = Finisher(self, lockstep=not self.realtime, on_take_error=(lambda: None) if self.realtime else None)
        self.clock = self.get_clock()

        self.bundle_pub = self.create_publisher(ActorWeightsBundle, topics.BUNDLE, topics.hot_qos(self.realtime))
        self.status_pub = self.create_publisher(GameStatus, topics.STATUS, topics.MONITOR_WRITER_QOS)
        self.checkpoint_pubs = [
            self.create_publisher(LearningDiagnostics, topics.checkpoint_topic(i + 1), topics.CHECKPOINT_QOS)
            for i in range(self.N)
        ]
        subscribe_with_info(self, ActorWeights, topics.ACTOR_WEIGHTS, self._on_weights,
                            topics.realtime_reader_qos(self.N) if self.realtime else topics.LOCKSTEP_QOS)
        self.takes_state = topics.coordinator_takes_state(self.realtime, self.N)
        if self.takes_state:
            subscribe_with_info(self, State, topics.STATE, self._on_state, topics.LOCKSTEP_QOS)
        self.create_subscription(LearningDiagnostics, topics.DIAGNOSTICS, self._on_diagnostics, topics.MONITOR_QOS)
        self.bundle_msg = ActorWeightsBundle(num_players=self.N, basis_size=self.p)
        self.bundle_msg.header.frame_id = self.frame_id
        self.create_timer(self.status_period, self._on_status_timer)
        self.create_timer(0.5, self._publish_checkpoints)
        self.awaiting_final: set = set()  # realtime, after finished: players whose final diagnostics are due
        self.final_deadline_ns = None
        self.create_timer(0.05, self._check_final)
        self.peer_wait = PeerWait(self, self._awaited, self.peer_timeout, lambda: self.finisher.finish(PEER_TIMEOUT_EXIT),
                                  self.peer_report, self.peer_report)
        self.changed = False  # realtime: a player's weights changed since the last bundle
        if self.realtime:
            self.create_timer(run.learning_every / run.rate, self._on_tick)  # at most one bundle per learning update
        players = {f"player_{i + 1}" for i in range(self.N)}
        self.guard.watch(topics.ACTOR_WEIGHTS, players)
        self.guard.watch(topics.DIAGNOSTICS, players)
        if self.takes_state:
            self.guard.watch(topics.STATE, topics.STATE_SOURCES, single=True)
        warn_unused_overrides(self)
        self.get_logger().info(f"{self.mode} coordinator of {self.N} players, {self.num_steps} steps")

    def _now(self) -> int:
        return now_ns(self.clock)

    def _on_weights(self, msg: ActorWeights, info=None):
        i = msg.player - 1
        reason = checks.check_player(msg.player, self.N)
        locked = reason is None and not self.realtime
        if locked and not self.guard.from_source(topics.ACTOR_WEIGHTS, info, msg.player):
            return  # lockstep: not the next weights of that player's writer
        reason = reason or checks.check_vector(msg.actor_weights, self.p) or \
            checks.check_stamp(msg.header.stamp.sec, msg.header.stamp.nanosec, now_ns(self.clock))
        if reason is None and self.present[i]:
            if self.realtime:
                if checks.check_realtime_step(msg.step, int(self.latest_step[i]), self.max_step_jump, self.jump_gates, ("weights", i)):
                    reason = checks.STEP_JUMP
            elif checks.check_lockstep_step(msg.step, self.next_bundle):
                reason = checks.STEP_OUT_OF_WINDOW
        if reason is None and not self.realtime and msg.step >= self.next_bundle:
            held = self.pending.get(msg.step)
            if held is not None and held[0][i] is not None and not np.array_equal(held[0][i], msg.actor_weights):
                reason = checks.DUPLICATE_CONFLICT  # a second, different ActorWeights k of player i
        if reason:
            self.guard.reject(reason, "actor_weights", f"player {msg.player}, step {msg.step}, {len(msg.actor_weights)} values")
            return
        if locked:
            self.guard.source_took(topics.ACTOR_WEIGHTS, info, msg.player)
        self.heard_ns[i] = self._now()
        if not self.present[i]:
            self.present[i] = True
            if all(self.present) and self.state == "waiting":
                self.state = "running"
                self._publish_status()
        if msg.step >= self.latest_step[i]:
            if self.realtime:
                self._follow_learning(i, msg.step)
            self.latest[i] = np.frombuffer(msg.actor_weights, dtype=float)
            self.latest_step[i] = msg.step
            self.changed = True
        if self.realtime or msg.step < self.next_bundle:
            return
        entry = self.pending.get(msg.step)
        if entry is None:
            entry = self.pending[msg.step] = [[None] * self.N, 0]
        if entry[0][i] is None:
            entry[1] += 1
        entry[0][i] = msg.actor_weights
        while self.next_bundle in self.pending and self.pending[self.next_bundle][1] == self.N:
            rows = self.pending.pop(self.next_bundle)[0]
            weights = array("d")
            for row in rows:
                weights.extend(row)
            self._publish_bundle(self.next_bundle, weights, [self.next_bundle] * self.N)
            # Bundle k means every player has used State k-1, so the plant is at step k.
            self.step = max(self.step, self.next_bundle)
            self.next_bundle += 1
        self._check_finished()

    def _follow_learning(self, i: int, step: int):
        """Realtime: weights of player i after ``step`` learning steps (samples). The run's
        duration is timed from the first weights learned from a state (a step past the one the
        player joined with: within one exchange period of the plant's first state) once every
        player is present, and the game's step is the newest the players have learned up to."""
        if self.joined_step[i] is None:
            self.joined_step[i] = step
        elif self.started_ns is None and step > self.joined_step[i] and self.state == "running":
            self.started_ns = self._now()
        self.step = max(self.step, step)

    def _publish_bundle(self, step: int, weights: array, source_steps):
        msg = self.bundle_msg
        stamp(msg.header, self.clock)
        msg.step = step
        msg.actor_weights = weights
        msg.source_steps = [int(s) for s in source_steps]
        msg.present = list(self.present)
        self.bundle_pub.publish(msg)

    def _on_tick(self):
        # realtime: the latest weights of everyone, whatever their age, when one has changed
        # (an unchanged bundle would cost every player a delivery for nothing).
        if not any(self.present) or self.state in ("finished", "diverged"):
            return
        if self.changed:
            self.changed = False
            self._publish_bundle(self.next_bundle, doubles(self.latest), self.latest_step)
            self.next_bundle += 1
        if self.started_ns is not None and self._now() - self.started_ns >= self.duration_ns:
            self._finish()

    def _on_state(self, msg: State, info=None):
        # Lockstep with one player only (topics.coordinator_takes_state).
        if not self.guard.from_source(topics.STATE, info):
            return
        reason = checks.check_vector(msg.x, self.n) or checks.check_stamp(
            msg.header.stamp.sec, msg.header.stamp.nanosec, now_ns(self.clock))
        if reason is None and checks.check_lockstep_step(msg.step, self.last_state_step + 1):
            reason = checks.STEP_OUT_OF_WINDOW
        if reason:
            self.guard.reject(reason, "state", f"step {msg.step}, {len(msg.x)} values")
            return
        self.guard.source_took(topics.STATE, info)
        self.step = max(self.step, msg.step)
        self.last_state_step = max(self.last_state_step, msg.step)
        self._check_finished()

    def _check_finished(self):
        # The last bundle, every player's final learning state (which then goes out on
        # `checkpoints`, transient local, for whoever reports the result) and, where the
        # coordinator takes it, the last state (else the plant sends it before it stops).
        state_done = self.last_state_step >= self.num_steps or not self.takes_state
        if self.next_bundle > self.num_steps and state_done and all(
            i in self.checkpoints and self.checkpoints[i].step >= self.num_steps for i in range(self.N)
        ):
            self._finish()

    def _awaited(self):
        """What the coordinator still waits for at start-up (PeerWait), or None."""
        if self.state != "waiting":
            return None
        return "players " + ", ".join(str(i + 1) for i in range(self.N) if not self.present[i]) + " (no actor weights yet)"

    def _finish(self):
        if self.state in ("finished", "diverged"):
            return
        # Realtime: the result is every present player's final learning state, which each
        # sends on "finished"; a player silent at the end (stale) is not waited for.
        stale = self._stale() if self.realtime else []
        self.state = "finished"
        self._publish_checkpoints()
        self._publish_status()
        if self.realtime:
            for player in stale:
                old = self.checkpoints.get(player - 1)
                self.get_logger().warning(f"player {player} is silent at the end of the run; its result is its checkpoint "
                                          + (f"of step {old.step}" if old is not None else "(none)"))
            self.awaiting_final = {i for i in range(self.N) if self.present[i] and i + 1 not in stale}
            self.final_deadline_ns = self._now() + int(self.final_timeout * 1e9)
            self._check_final()
        else:
            self._close()

    def _diverge(self, divergence):
        """A player's run left its bounds: say "diverged" on status (with what and where), so that
        every node stops, and exit with DIVERGED_EXIT; the checkpoints keep each player's last state."""
        if self.state in ("finished", "diverged"):
            return
        self.state = "diverged"
        self.diverged = divergence
        self.get_logger().error(f"DIVERGED: {divergence.node} at t = {divergence.time:.6g} s: {divergence.what} reached "
                                f"{divergence.value:.3g}, beyond its bound {divergence.bound:.3g}; every node stops")
        self._publish_checkpoints()
        self._publish_status()
        self.finisher.finish(DIVERGED_EXIT, [self.status_pub, *self.checkpoint_pubs])

    diverged = None  # the nash_cl_msgs/Divergence that ended the run

    def _check_final(self):
        if self.final_deadline_ns is None or self.finisher.done:
            return
        if self.awaiting_final and self._now() < self.final_deadline_ns:
            return
        for i in sorted(self.awaiting_final):
            old = self.checkpoints.get(i)
            self.get_logger().warning(f"player {i + 1}'s final diagnostics did not arrive within {self.final_timeout:g} s of "
                                      "finished; its result is its checkpoint "
                                      + (f"of step {old.step}" if old is not None else "(none)"))
        self.final_deadline_ns = None
        self._close()

    def _close(self):
        self._publish_checkpoints()
        self.get_logger().info(f"finished at step {self.step}; refused {self.guard.rejections.counts or 'nothing'}"
                               + (f"; other publishers: {self.guard.conflicts}" if self.guard.conflicts else ""))
        self.finisher.finish(0, [self.status_pub, self.bundle_pub, *self.checkpoint_pubs])

    def _on_diagnostics(self, msg: LearningDiagnostics):
        i = msg.player - 1
        p = self.p
        if checks.check_player(msg.player, self.N) or len(msg.critic_weights) != p or len(msg.actor_weights) != p \
                or len(msg.gamma) != p * p:
            self.guard.reject(checks.BAD_PLAYER if checks.check_player(msg.player, self.N) else checks.WRONG_SIZE,
                              "diagnostics", f"player {msg.player}")
            return
        if not self.realtime and self.present[i] and checks.check_lockstep_step(msg.step, int(self.latest_step[i])):
            self.guard.reject(checks.STEP_OUT_OF_WINDOW, "diagnostics", f"player {msg.player}, step {msg.step}")
            return
        if 0 <= i < self.N:
            old = self.checkpoints.get(i)
            if old is None or msg.step >= old.step or msg.final:
                self.checkpoints[i] = msg
                self.checkpoint_dirty.add(i)
            self.heard_ns[i] = self._now()
            if len(msg.diverged):
                self._diverge(msg.diverged[0])
                return
            if msg.final and i in self.awaiting_final:
                self.awaiting_final.discard(i)
                self._check_final()
            if not self.realtime and msg.step >= self.num_steps:
                self._check_finished()

    def _publish_checkpoints(self):
        for i in sorted(self.checkpoint_dirty):
            self.checkpoint_pubs[i].publish(self.checkpoints[i])
        self.checkpoint_dirty.clear()

    def _stale(self) -> list:
        if self.state != "running":
            return []
        if self.realtime and self.started_ns is None:
            return []  # waiting for the plant's first state: no one owes weights yet
        now, limit = self._now(), int(self.stale_timeout * 1e9)
        # In lockstep a player owes the weights of step k+1 once State k and Bundle k exist;
        # one that is silent while waiting for the plant (at the start, say) is not stale.
        # Without the state: a player owes the step another player has already reached.
        if self.takes_state:
            owed = min(self.last_state_step, self.next_bundle - 1) + 1
        else:
            owed = max(int(s) for s, seen in zip(self.latest_step, self.present) if seen)
        stale = []
        for i in range(self.N):
            # Realtime: silence counts from the first state at the earliest.
            if not self.present[i] or now - (max(self.heard_ns[i], self.started_ns) if self.realtime else self.heard_ns[i]) <= limit:
                continue
            if self.realtime or int(self.latest_step[i]) < owed:
                stale.append(i + 1)
        return stale

    def _publish_status(self):
        msg = GameStatus(mode=self.mode, state=self.state, num_players=self.N, step=int(self.step))
        stamp(msg.header, self.clock)
        msg.header.frame_id = self.frame_id
        msg.time = float(self.step * self.h)
        msg.missing_players = [i + 1 for i in range(self.N) if not self.present[i]]
        msg.stale_players = self._stale()
        if self.diverged is not None:
            msg.diverged = [self.diverged]
        self.guard.fill(msg)
        self.status_pub.publish(msg)

    def _on_status_timer(self):
        if self.state not in ("finished", "diverged"):
            self._publish_status()


def main(args=None):
    run_node(CoordinatorNode, args, "coordinator")


if __name__ == "__main__":
    main()
