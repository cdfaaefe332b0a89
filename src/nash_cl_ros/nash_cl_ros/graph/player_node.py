"""player: one player's critic, least-squares gain and actor (core.runs.agents.PlayerAgent).

Started once per player: ``-p player_index:=i -r __node:=player_i``; the params file's
``/**/player_i`` section gives its learner. It holds only its own learning state and
learns about the others from the coordinator's bundle of actor weights.

lockstep: on State k it publishes Control k (which needs only its own W_ai); on State k and
Bundle k it runs one Euler step of the update laws and publishes its ActorWeights k+1 (and
LearningDiagnostics every run.record_every steps and at the last), so every player uses the
weights of step k of all the others. k counts samples: with run.sample_period S x
run.time_step the step of sample k is S Euler steps of run.time_step at x_k with Bundle k held
(PlayerAgent.observe + learn), and record_every counts samples.

realtime: a state is answered at once with the control from the latest actor weights (no
control timer, nothing republished without a new state); states that queued up meanwhile are
all kept for the learning and only the newest is answered. The learning comes after whatever
the executor has queued (the other players of the same process answer first): passes of
PASS_SAMPLES samples, the laws integrated at run.time_step with the latest bundle held
(core.runs.agents.PlayerAgent.learn), until every sample is learned over; at the record rate
the diagnostics go out with the learning's lag and the latency from a state's stamp to its
control's publication. A timer at run.learning_rate (default at most 100 Hz,
RunSettings.learning_every) exchanges the actor weights. Missing inputs are counted
(lost_messages), never fatal. A player started in realtime mode first looks for its checkpoint on
``checkpoints/player_<i>`` and, if the game is already running, resumes from it (a restarted
player rejoining).

Gains learner.eta_c1|eta_c2|eta_a1|eta_a2|beta|nu|gamma_max may be changed at runtime
(set_parameters): the whole new gain set is validated, then applied, or refused.
"""
from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, GameStatus, LearningDiagnostics, State
from nash_cl_msgs.msg import Control
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from . import topics
from ..core.runs.agents import PlayerAgent
from ..core.runs.divergence import DivergedError
from ..core.runs.samples import spacing_warning
from ..core.runs.step_limit import check_graph_learning_step
from ..core.errors import ConfigError
from ..core.learning.identifier import identifier_warnings
from . import message_checks as checks
from .input_guard import InputGuard
from .latency import LatencyMeter
from .lifecycle import DIVERGED_EXIT, PEER_TIMEOUT_EXIT, Finisher, PeerWait
from .messages import divergence_msg, doubles, now_ns, fill_diagnostics, stamp, subscribe_with_info, take_pending
from .process import run_node
from .params import RUNTIME_GAINS, declare_game_config, declare_node_parameter, declare_peer_wait, \
    warn_unused_overrides


# Samples one learning pass takes: after it, whatever arrived meanwhile (the next state, another
# node's message in the same process) is handled before the next pass.
PASS_SAMPLES = 1
# States whose spacing is compared with run.sample_period, once, at the start of a realtime run.
SPACING_SAMPLES = 20


class PlayerNode(Node):
    def __init__(self, node_name: str = "player", **kwargs):
        # kwargs as rclpy's Node takes them (namespace, cli_args, parameter_overrides,
        # use_global_arguments): graph.process hosts several nodes in one process that way.
        super().__init__(node_name, **kwargs)
        index = declare_node_parameter(self, "player_index", 1, "This player's number i, 1..N.", 1, 1000)
        self.index = index
        self.config = declare_game_config(self, index - 1)
        self.checkpoint_wait = declare_node_parameter(
            self, "checkpoint_wait", 3.0,
            "Realtime: seconds to wait for this player's checkpoint, once the coordinator's checkpoint topic is "
            "discovered, when the game is already running.",
            0.0, 3600.0,
        )
        self.peer_timeout, self.peer_report = declare_peer_wait(self)
        game = self.config.game
        self.agent = PlayerAgent(self.config, index - 1)
        # Realtime learns over the buffered samples at run.time_step at any learning rate.
        step_warning = check_graph_learning_step(self.config, self.agent.game, [index - 1], buffered=True)  # ConfigError: refused
        if step_warning:
            self.get_logger().warning(step_warning)
        self.num_players, self.basis_size = game.num_players, game.basis_size
        self.frame_id = game.name
        run = self.config.run
        self.h = run.time_step
        self.num_steps = run.num_samples  # steps of the exchange: samples (run.sample_period)
        self.substeps = run.substeps
        self.record_every = run.record_every
        self.realtime = run.mode == "realtime"
        self.states: dict = {}
        self.bundles: dict = {}
        self.late_steps = 0
        self.lost_messages = 0
        self.jump_gates = {}  # streams waiting for a step jump to be confirmed (graph.message_checks)
        self.max_step_jump = declare_node_parameter(
            self, "max_step_jump", checks.DEFAULT_MAX_STEP_JUMP,
            "Realtime: a state or bundle more than this many steps past the last one taken is refused.", 1, 2 ** 62)
        self.guard = InputGuard(self)
        self.n, self.m_total = game.state_dim, sum(game.input_dims)
        self.finisher = Finisher(self, lockstep=not self.realtime, on_take_error=self._on_lost if self.realtime else None)
        self.clock = self.get_clock()

        self.control_pub = self.create_publisher(Control, topics.CONTROL, topics.hot_qos(self.realtime))
        self.weights_pub = self.create_publisher(ActorWeights, topics.ACTOR_WEIGHTS, topics.hot_qos(self.realtime))
        self.diag_pub = self.create_publisher(LearningDiagnostics, topics.DIAGNOSTICS, topics.MONITOR_WRITER_QOS)
        subscribe_with_info(self, GameStatus, topics.STATUS, self._on_status, topics.MONITOR_QOS)
        # Reusable messages: the hot path fills fields instead of building objects.
        self.control_msg = Control(player=index)
        self.control_msg.header.frame_id = self.frame_id
        self.weights_msg = ActorWeights(player=index)
        self.weights_msg.header.frame_id = self.frame_id
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.seen = {"state": False, "bundle": False}  # a first state / bundle has arrived (PeerWait)
        self.control_step = -1  # the step of the last control sent
        self.game_state = None  # the coordinator's newest GameStatus.state
        self.count_pending = False  # started from the initial weights into a running game (see _continue_count)

        if self.realtime:
            self.joined = False
            self.checkpoint = None
            self.latest_state = None
            self.latest_bundle = None
            # A control later than one control period after its state's stamp is a late step of
            # this player's own (the deadline itself is the plant's or robot side's next sample).
            self.late_ns = int(1e9 / run.rate)
            self.latency = LatencyMeter()
            self.learning_lag = 0.0
            self.next_record = self.record_every  # learning step of the next diagnostics
            self.controls_sent = 0
            self.pass_posted = False  # a learning pass waits in the executor's queue
            self.state_times = []  # the first SPACING_SAMPLES states' times (_check_spacing)
            self.first_sample = True  # the learning's clock starts at the first sample taken
            # Latest value: a reader that was cut off or is slow gets the newest, not a backlog.
            self.state_sub = self.create_subscription(State, topics.STATE, self._on_states, topics.realtime_reader_qos())
            self.create_subscription(ActorWeightsBundle, topics.BUNDLE, functools.partial(self._on_latest, "bundle"),
                                     topics.realtime_reader_qos())
            self.create_subscription(LearningDiagnostics, topics.checkpoint_topic(index), self._on_checkpoint,
                                     topics.CHECKPOINT_QOS)
            self.checkpoint_topic = self.resolve_topic_name(topics.checkpoint_topic(index))
            self.join_deadline = None  # set when the coordinator's checkpoint topic is discovered
            self._join_timer = self.create_timer(0.05, self._try_join)
            self.create_timer(1.0 / run.exchange_rate, self._on_learning_tick)
        else:
            # Lockstep loses nothing: each stream is its writer's unbroken sequence (InputGuard.from_source).
            subscribe_with_info(self, State, topics.STATE, self._on_state, topics.LOCKSTEP_QOS)
            subscribe_with_info(self, ActorWeightsBundle, topics.BUNDLE, self._on_bundle, topics.LOCKSTEP_QOS)
            self._publish_weights()  # step 0: the initial actor weights, latched for the coordinator
        self.guard.watch(topics.STATE, topics.STATE_SOURCES, single=True)
        self.guard.watch(topics.BUNDLE, {"coordinator"}, single=True)
        self.guard.watch(topics.STATUS, {"coordinator"}, single=True)
        self.peer_wait = PeerWait(self, self._awaited, self.peer_timeout, lambda: self.finisher.finish(PEER_TIMEOUT_EXIT),
                                  self.peer_report, self.peer_report)
        warn_unused_overrides(self)
        self.get_logger().info(
            f"player {index} of {self.num_players} ({run.mode}), p = {self.basis_size}, "
            f"{int(self.agent.learner.num_points[0])} extrapolation points"
        )

    def _awaited(self):
        """What this player still waits for at start-up (PeerWait), or None."""
        missing = []
        if not self.seen["state"]:
            missing.append(f"the first state on {self.resolve_topic_name(topics.STATE)} (from the plant, which waits "
                           "for all its subscribers, or a robot_bridge)")
        if not self.seen["bundle"]:
            missing.append(f"the first actor weights bundle on {self.resolve_topic_name(topics.BUNDLE)} (from the coordinator)")
        return " and ".join(missing) or None

    # -- lockstep -------------------------------------------------------------------------
    def _state_refused(self, msg: State) -> bool:
        """Checks of a State (sizes, finite values, stamp), counted and warned about."""
        reason = checks.check_state(msg.x, msg.applied_controls, self.n, self.m_total, msg.time) or checks.check_stamp(
            msg.header.stamp.sec, msg.header.stamp.nanosec, now_ns(self.clock))
        if reason:
            self.guard.reject(reason, "state", f"step {msg.step}, {len(msg.x)} values")
        return reason is not None

    def _bundle_refused(self, msg: ActorWeightsBundle) -> bool:
        reason = checks.check_bundle(msg.num_players, msg.basis_size, msg.actor_weights, msg.source_steps, msg.present,
                                     self.num_players, self.basis_size)
        if reason:
            self.guard.reject(reason, "actor_weights_bundle", f"step {msg.step}")
        return reason is not None

    def _window_refused(self, step: int, stream: str) -> bool:
        if checks.check_lockstep_step(step, self.agent.step):
            self.guard.reject(checks.STEP_OUT_OF_WINDOW, stream, f"step {step} while at step {self.agent.step}")
            return True
        return False

    def _on_state(self, msg: State, info=None):
        if not self.guard.from_source(topics.STATE, info) or self._state_refused(msg):  # counted even if old
            return
        if msg.step >= self.agent.step and self._window_refused(msg.step, "state"):
            return
        self.guard.source_took(topics.STATE, info)
        self.seen["state"] = True
        if msg.step >= self.agent.step:
            held = self.states.get(msg.step)
            if held is not None:  # a second State for a step: the first one stays
                if not (np.array_equal(held[0], np.frombuffer(msg.x, dtype=float)) and held[1] == msg.time):
                    self.guard.reject(checks.DUPLICATE_CONFLICT, "state", f"step {msg.step}")
                return
            self.states[msg.step] = (np.frombuffer(msg.x, dtype=float), msg.time, np.frombuffer(msg.applied_controls, dtype=float))
            self._advance()

    def _on_bundle(self, msg: ActorWeightsBundle, info=None):
        if not self.guard.from_source(topics.BUNDLE, info) or self._bundle_refused(msg):
            return
        if msg.step >= self.agent.step and self._window_refused(msg.step, "actor_weights_bundle"):
            return
        self.guard.source_took(topics.BUNDLE, info)
        self.seen["bundle"] = True
        if msg.step >= self.agent.step:
            if msg.step in self.bundles:
                if not np.array_equal(self.bundles[msg.step].ravel(), np.frombuffer(msg.actor_weights, dtype=float)):
                    self.guard.reject(checks.DUPLICATE_CONFLICT, "actor_weights_bundle", f"step {msg.step}")
                return
            self.bundles[msg.step] = np.frombuffer(msg.actor_weights, dtype=float).reshape(self.num_players, self.basis_size)
            self._advance()

    def _advance(self):
        # Control k needs only x_k and this player's own W_ai(k), so it goes out as soon as
        # x_k is here: the plant steps while the weights make their round through the
        # coordinator. The update of step k needs x_k and Bundle k; its weights go out
        # before the next control, as they are what the next step waits for.
        while self.agent.step < self.num_steps and not self.finisher.done:
            k = self.agent.step
            state = self.states.get(k)
            if state is None:
                return
            if self.control_step < k:
                self.agent.observe(k, state[0], state[2], state[1])  # the identifier's data of step k - 1
                self._publish_control(k, state[0], state[1])
            bundle = self.bundles.pop(k, None)
            if bundle is None:
                return
            del self.states[k]
            self._update(k, state[0], bundle)

    def _publish_control(self, k: int, x, t: float):
        msg = self.control_msg
        stamp(msg.header, self.clock)
        msg.step = k
        u = self.agent.control(x, t)
        self.control_step = k
        if not np.isfinite(u).all():  # never sent: the plant would refuse it anyway
            self.guard.reject(checks.NON_FINITE, "control (own)", f"step {k}: the policy gave {u.tolist()}")
            return False
        msg.u = doubles(u)
        self.control_pub.publish(msg)
        return True

    def _update(self, k: int, x, bundle):
        step = k + 1
        publish = step % self.record_every == 0 or step >= self.num_steps
        try:
            if self.substeps == 1:
                diag = self.agent.update(x, bundle, self.h, diagnostics=publish)
            else:  # sample k, observed with Control k: its S Euler steps at x_k, Bundle k held
                diag = self.agent.learn(bundle, diagnostics=publish).diagnostics
        except DivergedError as exc:
            self._diverged(exc.divergence)
            return
        self._publish_weights()
        if publish:
            self._publish_diagnostics(diag, final=step >= self.num_steps)

    def _publish_weights(self):
        msg = self.weights_msg
        stamp(msg.header, self.clock)
        msg.step = self.agent.step
        msg.actor_weights = doubles(self.agent.actor_weights)
        self.weights_pub.publish(msg)

    def _publish_diagnostics(self, diag, final: bool = False):
        msg = LearningDiagnostics(player=self.index, step=self.agent.step, final=final)
        stamp(msg.header, self.clock)
        msg.header.frame_id = self.frame_id
        fill_diagnostics(msg, diag)
        msg.late_steps = self.late_steps
        msg.lost_messages = self.lost_messages
        if self.realtime:
            msg.learning_lag = self.learning_lag
            msg.latency_mean, msg.latency_p99, msg.latency_max, msg.latency_count = self.latency.summary()
        self.guard.fill(msg)
        self.diag_pub.publish(msg)

    # -- realtime -------------------------------------------------------------------------
    def _on_states(self, msg: State):
        """A state, and any that arrived behind it (this player was busy): every one observed
        (the learning goes over each sample), only the newest answered, so that a burst is not
        answered state by state with controls the robot no longer needs."""
        newest = self._on_latest("state", msg)
        for behind, _ in take_pending(self.state_sub, self._on_lost):
            newest = self._on_latest("state", behind) or newest
        if newest is not None:
            self._answer(*newest)

    def _on_latest(self, stream: str, msg):
        """The newest State (``stream`` "state") or ActorWeightsBundle ("bundle"): checked, a
        step jump confirmed first, steps skipped counted as lost, an older one ignored. A state
        to answer is observed and returned, (msg, x, stamp ns); None otherwise."""
        state = stream == "state"
        latest = self.latest_state if state else self.latest_bundle
        last = None if latest is None else latest[0]
        if self._state_refused(msg) if state else self._bundle_refused(msg):
            return
        self.seen[stream] = True
        if checks.check_realtime_step(msg.step, last, self.max_step_jump, self.jump_gates, stream):
            self.guard.reject(checks.STEP_JUMP, "state" if state else "actor_weights_bundle", f"step {msg.step} after {last}")
            return
        if last is not None and msg.step > last + 1:
            self.lost_messages += msg.step - last - 1
        if last is not None and msg.step <= last:
            return None
        stamp_ns = msg.header.stamp.sec * 1000000000 + msg.header.stamp.nanosec
        if state:
            x = np.array(msg.x)
            self.latest_state = (msg.step, x, msg.time)
            self.latest_state_ns = stamp_ns
            if self.joined and not self.count_pending and not self.finisher.done:
                self._observe(msg, x)
                return msg, x, stamp_ns
        else:
            self.latest_bundle = (msg.step, np.array(msg.actor_weights).reshape(self.num_players, self.basis_size))
            self.latest_bundle_ns = stamp_ns
            if self.count_pending:
                self._continue_count(msg)

    def _on_checkpoint(self, msg: LearningDiagnostics):
        # The latched newest checkpoint of this player (depth 1); join on the next tick.
        if self.joined or msg.player != self.index:
            return
        p = self.basis_size
        reason = checks.check_vector(msg.critic_weights, p) or checks.check_vector(msg.actor_weights, p) or \
            checks.check_vector(msg.gamma, p * p) or (None if checks.finite(msg.theta_hat) else checks.NON_FINITE)
        if reason:
            self.guard.reject(reason, "checkpoint", f"step {msg.step}")
            return
        if self.checkpoint is None or msg.step >= self.checkpoint.step:
            self.checkpoint = msg

    def _try_join(self):
        # A checkpoint of this player: a restart, resume from it. A fresh game (coordinator
        # still waiting for players) starts from the initial weights; so does a running one if
        # no checkpoint came within checkpoint_wait of discovering the coordinator's checkpoint
        # topic (counted from the discovery, not from this node's start: a process started
        # on a loaded machine can take seconds to discover the others).
        if self.joined:
            return
        if self.checkpoint is not None:
            msg = self.checkpoint
            self.agent.restore(msg.step, msg.critic_weights, msg.gamma, msg.actor_weights, msg.theta_hat)
            self.late_steps, self.lost_messages = msg.late_steps, msg.lost_messages
            self.get_logger().info(f"rejoining from the checkpoint of step {msg.step}")
            self._join()
            return
        if self.game_state == "waiting":
            self._join()
            return
        now = now_ns(self.clock)
        if self.join_deadline is None:
            if self.count_publishers(self.checkpoint_topic) > 0:
                self.join_deadline = now + int(self.checkpoint_wait * 1e9)
        elif now >= self.join_deadline and self.game_state == "running":
            self.get_logger().warning(
                f"no checkpoint of this player arrived within {self.checkpoint_wait:g} s of finding the coordinator; "
                "starting from the initial weights")
            self.count_pending = True
            self._join()

    def _join(self):
        self.joined = True
        self._join_timer.cancel()
        if not self.count_pending:
            self._publish_weights()

    def _continue_count(self, bundle: ActorWeightsBundle):
        """Started from the initial weights into a running game: the count of this player's
        updates continues the coordinator's (the bundle's source step for it). Counted from 0,
        its weights would be older by their step than the last ones the coordinator holds
        of its predecessor, which it would go on sharing: the others would learn against an
        actor this player no longer has (a run was seen to diverge that way)."""
        i = self.index - 1
        if bundle.present[i]:
            self.agent.continue_from(int(bundle.source_steps[i]) + 1)
            self.get_logger().info(f"the count of this player's updates continues from step {self.agent.step}")
        self.count_pending = False
        self._publish_weights()

    def _on_lost(self):
        self.lost_messages += 1

    def _observe(self, msg: State, x):
        """A new state kept for the learning. The sample's learning step is its time over
        run.sample_period (a plant's states: its step; a robot's: the periods since its sample
        before, taken at its state, so the laws sub-step between samples at run.time_step,
        run.sample_period / run.time_step steps a period)."""
        learning_step = int(round(msg.time / self.agent.period))
        if self.first_sample:  # joined a running game or rejoined: no catching up over what it missed
            self.agent.continue_from(learning_step)
            self.first_sample = False
        self.agent.observe(msg.step, x, np.array(msg.applied_controls), msg.time, learning_step=learning_step)
        if self.state_times is not None:
            self.state_times.append(msg.time)
            if len(self.state_times) == SPACING_SAMPLES:
                self._check_spacing()

    def _check_spacing(self):
        """States further apart than run.sample_period: said once, with the setting (an
        identifier's windows count samples of the period)."""
        warning = spacing_warning(self.state_times, self.agent.period)
        self.state_times = None
        if warning and self.agent.identifier is not None:
            self.get_logger().warning(warning)

    def _answer(self, msg: State, x, stamp_ns: int):
        """The newest state: its control from the latest actor weights, published at once; the
        learning over the samples comes after whatever is queued already (``_post_pass``)."""
        if self._publish_control(msg.step, x, msg.time):
            latency = now_ns(self.clock) - stamp_ns
            self.latency.add(latency * 1e-9)
            if latency > self.late_ns:
                self.late_steps += 1
            self.controls_sent += 1
        self._post_pass()

    def _post_pass(self):
        """Queue a learning pass behind the executor's pending work: the other players hosted in
        this process answer the same state first, and a state that arrives during a pass waits
        for at most PASS_SAMPLES samples of learning. The passes go on, one a turn, until every
        sample is learned over, so the work is spread over the states instead of bunched on a
        timer (a bunch would hold up the answers)."""
        if not self.pass_posted and self.latest_bundle is not None and len(self.agent.samples):
            self.pass_posted = True
            self.executor.create_task(self._on_pass)

    def _on_pass(self):
        self.pass_posted = False
        if self.finisher.done or not self._learn(PASS_SAMPLES):
            return
        self._post_pass()

    def _learn(self, limit=None) -> bool:
        """Integrate the laws over the pending samples (at most ``limit``), the latest bundle
        held; the diagnostics out when the record step is reached. False once diverged."""
        publish = self.agent.step + 1 >= self.next_record  # this pass may reach the record step
        try:
            learning_pass = self.agent.learn(self.latest_bundle[1], diagnostics=publish, limit=limit)
        except DivergedError as exc:
            self._diverged(exc.divergence)
            return False
        if learning_pass.substeps:
            self.learning_lag = learning_pass.lag_s
            warning = learning_pass.warning
            if warning:
                self.get_logger().warning(warning, throttle_duration_sec=5.0)
            if learning_pass.diagnostics is not None and self.agent.step >= self.next_record:
                self.next_record = (self.agent.step // self.record_every + 1) * self.record_every
                self._publish_diagnostics(learning_pass.diagnostics)
        return True

    def _on_learning_tick(self):
        # The exchange at run.learning_rate: the actor weights out if they moved (the passes
        # learn; one is queued here for samples that waited for the first bundle). Created with
        # the node, not in a callback (entities made inside a callback change the executor's
        # wait set under it); idle until joined and a bundle is held.
        if not self.joined or self.count_pending or self.latest_bundle is None or self.finisher.done:
            return
        self._post_pass()
        if self.agent.step != self.weights_msg.step:
            self._publish_weights()
        else:
            self._warn_if_silent()

    def _warn_if_silent(self):
        if self.latest_state is None:
            return
        silent_ns = now_ns(self.clock) - self.latest_state_ns
        if silent_ns > self.peer_report * 1e9:  # the state's source went silent
            self.get_logger().warning(
                f"waiting for a new state on {self.resolve_topic_name(topics.STATE)} (none for "
                f"{silent_ns * 1e-9:.0f} s: the plant or robot_bridge is silent); the last was step "
                f"{self.latest_state[0]}", throttle_duration_sec=self.peer_report)

    # -- both -----------------------------------------------------------------------------
    def _diverged(self, divergence):
        """This player's run left its bounds: its last diagnostics say so (the coordinator then
        says "diverged" on status and every node stops), and it exits with DIVERGED_EXIT."""
        if self.finisher.done:
            return
        self.get_logger().error(f"DIVERGED: {divergence.line()}")
        msg = LearningDiagnostics(player=self.index, step=self.agent.step, final=True)
        stamp(msg.header, self.clock)
        msg.header.frame_id = self.frame_id
        learning = self.agent.learning
        msg.critic_weights, msg.actor_weights = doubles(learning.critic[0]), doubles(learning.actor[0])
        msg.gamma = doubles(learning.gamma[0])
        msg.bellman_error = msg.bellman_error_extrapolation_rms = float("nan")  # not evaluated beyond the bounds
        msg.late_steps, msg.lost_messages = self.late_steps, self.lost_messages
        msg.diverged = [divergence_msg(divergence, self.get_name())]
        self.guard.fill(msg)
        self.diag_pub.publish(msg)
        self.finisher.finish(DIVERGED_EXIT, [self.diag_pub])

    def _on_status(self, msg: GameStatus, info=None):
        if not self.guard.from_source(topics.STATUS, info):  # the coordinator's status only
            return
        if msg.num_players != self.num_players or msg.mode != self.config.run.mode:
            self.guard.reject(checks.WRONG_SIZE, "status", f"{msg.num_players} players, mode {msg.mode!r}")
            return
        self.guard.source_took(topics.STATUS, info)
        self.game_state = msg.state
        if msg.state == "diverged" and not self.finisher.done:
            what = msg.diverged[0] if len(msg.diverged) else None
            self.get_logger().error("stopping: the run diverged" + (
                f" ({what.node} at t = {what.time:.6g} s: {what.what} reached {what.value:.3g}, beyond {what.bound:.3g})"
                if what is not None else ""))
            self.finisher.finish(DIVERGED_EXIT, [self.control_pub, self.weights_pub, self.diag_pub])
            return
        if msg.state == "finished":
            if self.realtime and not self.finisher.done and self.joined and self.latest_state is not None \
                    and self.latest_bundle is not None:
                # The result of the run: the learning state as it is now, over every sample
                # taken (the coordinator waits for it).
                try:
                    self.agent.learn(self.latest_bundle[1], diagnostics=False)
                except DivergedError as exc:
                    self._diverged(exc.divergence)
                    return
                self._publish_diagnostics(self.agent.diagnostics(self.latest_state[1], self.latest_bundle[1]), final=True)
            if not self.finisher.done:
                if self.realtime:
                    mean, p99, worst, count = self.latency.summary()
                    self.get_logger().info(
                        f"finished after {self.agent.step * self.substeps} learning steps; {count} controls, latency mean {1e3 * mean:.3f} "
                        f"ms, p99 {1e3 * p99:.3f} ms, max {1e3 * worst:.3f} ms, {self.late_steps} later than a control "
                        f"period; learning lag {self.learning_lag:.3g} s; lost messages {self.lost_messages}")
                else:
                    self.get_logger().info(f"finished after {self.agent.step * self.substeps} learning steps; "
                                           f"lost messages {self.lost_messages}")
                if self.agent.identifier is not None:
                    status = self.agent.identifier.status()
                    for line in identifier_warnings([None] * (self.index - 1) + [status]):
                        self.get_logger().warning(line)
            self.finisher.finish(0, [self.control_pub, self.weights_pub, self.diag_pub])

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {}
        for parameter in parameters:
            name = parameter.name
            if not (name.startswith("learner.") and name.split(".", 1)[1] in RUNTIME_GAINS):
                # read_only descriptors already refuse structural parameters; this is the rest.
                return SetParametersResult(successful=False, reason=f"{name} cannot change at runtime; "
                                           f"only learner.{{{', '.join(RUNTIME_GAINS)}}} can")
            changes[name.split(".", 1)[1]] = parameter.value
        gains = self.config.players[self.index - 1].gains
        try:
            new = replace(gains, **{key: float(value) for key, value in changes.items()})
            new.validate("learner")
            self.agent.learner.set_gains(0, new)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f"bad value: {exc}")
        # Keep the config in step so that the next change starts from what is applied.
        players = list(self.config.players)
        players[self.index - 1] = replace(players[self.index - 1], gains=new)
        self.config = replace(self.config, players=tuple(players))
        self.get_logger().info(f"gains changed: {changes}")
        return SetParametersResult(successful=True)


def main(args=None):
    run_node(PlayerNode, args, "player")


if __name__ == "__main__":
    main()
