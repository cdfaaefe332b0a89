"""robot_bridge: connects a robot that speaks standard messages to the game graph.

robot --<state_type on state_topic>--> bridge --State on `state`--> players
players --Control on `control`--> bridge --<command_type on command_topic>--> robot

Each robot sample becomes one State (step 0, 1, 2, ...; time from the ROS clock since the first
sample). The players' latest controls, u_1 first, go into the command fields; in realtime a
player's block is zero while its control is missing or older than control_timeout (steady
clock; in lockstep a step's command holds every player's control of that step, so no clock
changes what a step computes), and the command is zeroed when the bridge stops. Realtime: a robot sample k + 1 that comes while a
player's newest control (every one that has arrived, dispatched by the executor or not) is
still for a state before k is late for that player (its control of sample k did not arrive in
time), counted per player and in all in every State (late_by_player, late_samples), until the
coordinator's status says the game finished. See docs/robots.md and ``nash_cl_ros.robot.bridge``.
"""
from __future__ import annotations


import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from nash_cl_msgs.msg import Control, GameStatus, State

from ..graph import topics
from ..graph.latency import LateSamples
from ..graph.messages import take_pending
from ..graph.params import declare_node_parameter
from ..graph.process import run_node
from .bridge import BridgeConfig, ControlMixer, MissingEntry, message_type_name
from ..core.errors import ConfigError

# name -> (default or type if unset, description); floats accept integers too.
PARAMETERS = {
    "state_topic": ("robot/odom_pose", "topic of the robot's state message"),
    "state_type": ("geometry_msgs/msg/PoseStamped",
                   "message type of state_topic, e.g. geometry_msgs/msg/PoseStamped, Pose, Twist, "
                   "TwistStamped, Point, PointStamped, Vector3, nav_msgs/msg/Odometry"),
    "state_fields": (["position.x", "position.y"],
                     "dotted field paths of the state x_1..x_n; for stamped types relative to the payload "
                     "(position.x = pose.position.x) or full; orientation.yaw/roll/pitch from a quaternion"),
    "state_reliability": ("best_effort", "QoS of the state subscription: best_effort (matches any publisher) or reliable"),
    "command_topic": ("robot/cmd_vel", "topic of the robot's command message"),
    "command_type": ("geometry_msgs/msg/Twist", "message type of command_topic, e.g. geometry_msgs/msg/Twist, "
                                                "TwistStamped, Vector3, Vector3Stamped, Accel"),
    "command_fields": (["linear.x", "linear.y"],
                       "dotted float field paths, one per control component: u_1 first, then u_2, ..."),
    "applied_fields": (Parameter.Type.STRING_ARRAY,
                       "field paths of the robot's state message holding the inputs it applied over the period "
                       "before the sample, one per command component (effort[shoulder], ...): State.applied_controls, "
                       "the identifiers' data; unset = the last command sent"),
    "command_frame_id": ("", "header.frame_id of stamped commands"),
    "command_rate": (20.0, "Hz at which the command is published with the latest controls; "
                           "0 = once per complete set of controls (all players at one step)"),
    "control_timeout": (0.5, "s; a player's command components are zeroed when its latest control is older"),
    "command_limit": (0.0, "clip every command component to [-limit, limit]; 0 = no limit"),
    "state_timeout": (0.5, "s; realtime: with no robot state for this long the command is zeroed until states "
                           "come again (a silent robot or a cut link); 0 = never"),
    "stepped_robot": (False, "the robot is a simulator that steps once per command (mujoco_robot in lockstep): with "
                             "run.mode lockstep, one command per complete set of controls of the newest state's step, "
                             "controls transient local, no zero command from the watchdog"),
    "state_time": ("receipt", "State.time from: receipt (the bridge's ROS clock when a sample arrives) or header "
                              "(the sample's header stamp: the robot's own clock, simulated time in lockstep)"),
    "num_players": (Parameter.Type.INTEGER, "number of players N; unset = game.num_players"),
    "input_dims": (Parameter.Type.INTEGER_ARRAY, "m_1..m_N; unset = game.input_dims"),
    "game.num_players": (Parameter.Type.INTEGER, "from the params file's /** section"),
    "game.input_dims": (Parameter.Type.INTEGER_ARRAY, "from the params file's /** section"),
    "game.state_dim": (Parameter.Type.INTEGER, "from the params file's /** section; checks state_fields"),
    "game.name": (Parameter.Type.STRING, "from the params file's /** section; header.frame_id of State"),
    "run.mode": (Parameter.Type.STRING, "from the params file's /** section: lockstep (a command per complete set of "
                                        "controls, of the newest state's step) or realtime (latest-value state)"),
}
FLOAT_PARAMETERS = ("command_rate", "control_timeout", "command_limit", "state_timeout")
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# Controls: reliable like the players' writers, but volatile: a bridge that (re)joins must not
# drive the robot with the players' history.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
STOP_ACK_TIMEOUT = Duration(seconds=0.5)  # longest wait for the final zero command's acknowledgement
WATCHDOG_PERIOD = 0.05  # s, staleness check when command_rate = 0 (at most control_timeout / 4)


class RobotBridge(Node):
    """Maps robot state messages onto `state` and the players' `control` onto robot commands."""

    def __init__(self, node_name: str = "robot_bridge", **kwargs):
        super().__init__(node_name, **kwargs)
        self.config = config = BridgeConfig.from_parameters({
            name: declare_node_parameter(self, name, default, description, read_only=False,
                                         dynamic_typing=name in FLOAT_PARAMETERS)
            for name, (default, description) in PARAMETERS.items()})
        self.mixer = ControlMixer(config.input_dims, config.control_timeout, config.command_limit)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.states_published = 0
        self._last_command = np.zeros(0)  # none yet: State.applied_controls stays empty
        self.states_rejected = 0
        self.late = LateSamples(config.num_players)
        self.state_msg = State()  # reused: the hot path fills fields
        self.state_msg.header.frame_id = config.game_name
        self.commands_published = 0
        self._first_time = None
        self._first_stamp_ns = None
        self.lockstep = not config.realtime and bool(self.get_parameter("stepped_robot").value)
        timeout = self.get_parameter("state_timeout").value
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout >= 0:
            raise ConfigError("state_timeout", f"must be a number >= 0, got {timeout!r}")
        self.state_timeout = float(timeout) if config.realtime else 0.0  # lockstep: the robot waits for us
        self._last_state_at = None  # steady s of the newest robot state
        self.robot_silent = False
        self.robot_silences = 0
        self._last_command_nonzero = False
        reliability = (ReliabilityPolicy.RELIABLE if config.state_reliability == "reliable"
                       else ReliabilityPolicy.BEST_EFFORT)
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=reliability)
        try:
            self.create_subscription(config.state_type, config.state_topic, self._on_robot_state, state_qos)
        except NameValidationException as exc:
            raise ConfigError("state_topic", str(exc).splitlines()[0]) from None
        try:
            self.command_pub = self.create_publisher(config.command_type, config.command_topic, COMMAND_QOS)
        except NameValidationException as exc:
            raise ConfigError("command_topic", str(exc).splitlines()[0]) from None
        # Realtime: the graph's latest-value QoS, so a cut link hands the players the newest
        # state, not a backlog. Lockstep: lossless, and the players' controls transient local
        # like every lockstep stream (the robot waits for each command, so none may be lost
        # to a late match; only the newest state's step is ever sent, so history is harmless).
        self.state_pub = self.create_publisher(State, topics.STATE, topics.hot_qos(config.realtime))
        # Realtime: late samples are counted while the game runs; once the coordinator says it
        # finished (or diverged) the players stop answering, and the samples the robot still
        # takes until the bridge is stopped are not late ones.
        self.game_over = False
        if config.realtime:
            self.create_subscription(GameStatus, topics.STATUS, self._on_status, topics.MONITOR_QOS)
        self.control_sub = self.create_subscription(Control, topics.CONTROL, self._on_control,
                                                    topics.LOCKSTEP_QOS if self.lockstep else CONTROL_QOS)
        self.command_rate = 0.0 if self.lockstep else config.command_rate  # a stepped robot: once per complete set
        period = (1.0 / self.command_rate if self.command_rate > 0
                  else min(WATCHDOG_PERIOD, config.control_timeout / 4))
        self.create_timer(period, self._on_timer, clock=self.steady)
        self.get_logger().info(
            f"{message_type_name(config.state_type)} {self.resolve_topic_name(config.state_topic)} "
            f"{list(config.state_map.full_paths)} -> State {self.resolve_topic_name(topics.STATE)}; "
            f"Control {self.resolve_topic_name(topics.CONTROL)} (N={config.num_players}, m={list(config.input_dims)}) -> "
            f"{message_type_name(config.command_type)} {self.resolve_topic_name(config.command_topic)} "
            f"{list(config.command_map.full_paths)} "
            f"{'at %g Hz' % self.command_rate if self.command_rate > 0 else 'per complete set'}, "
            f"timeout {config.control_timeout:g} s; {'realtime' if config.realtime else 'lockstep'}"
            f"{', a stepped robot' if self.lockstep else ''}, "
            f"State.time from {config.state_time}")

    def _read(self, field_map, msg, what: str = ""):
        """The values of ``field_map`` in the robot's ``msg``, or None when an entry is missing or
        a value not finite (the sample refused, counted and warned about)."""
        try:
            values = field_map.read(msg)
        except MissingEntry as exc:
            problem = f"robot state refused{what}: {exc}"
        else:
            if np.all(np.isfinite(values)):
                return values
            problem = f"robot state is not finite{what}: {values.tolist()}"
        self.states_rejected += 1
        self.get_logger().warning(problem, throttle_duration_sec=5.0)
        return None

    def _on_robot_state(self, msg) -> None:
        x = self._read(self.config.state_map, msg)
        if x is None:
            return
        applied = self._last_command  # what the robot was last told, unless it says what it applied
        if self.config.applied_map is not None:
            applied = self._read(self.config.applied_map, msg, " (applied_fields)")
            if applied is None:
                return
        now = self.get_clock().now()
        if self.config.state_time == "header":
            stamp_ns = msg.header.stamp.sec * 1000000000 + msg.header.stamp.nanosec
            if self._first_stamp_ns is None:
                self._first_stamp_ns = stamp_ns
            t = (stamp_ns - self._first_stamp_ns) * 1e-9
        else:
            if self._first_time is None:
                self._first_time = now
            t = (now - self._first_time).nanoseconds * 1e-9
        self._last_state_at = self._steady_s()
        if self.robot_silent:
            self.robot_silent = False
            self.get_logger().info(f"robot state again on {self.resolve_topic_name(self.config.state_topic)}")
        out = self.state_msg
        out.step, out.time, out.x = self.states_published, t, x.tolist()
        out.applied_controls = applied.tolist()  # the players' identifiers learn from it
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(now.nanoseconds, 1000000000)
        if self.config.realtime and self.states_published and not self.game_over:
            for control, _ in take_pending(self.control_sub):  # the controls that arrived before this sample
                self._on_control(control)
            self.late.take(self.states_published - 1, self.mixer.steps)
            out.late_samples, out.late_by_player = self.late.total, self.late.by_player
        self.state_pub.publish(out)
        self.states_published += 1

    def _on_status(self, msg: GameStatus) -> None:
        if msg.num_players == self.mixer.num_players and msg.state in ("finished", "diverged"):
            self.game_over = True

    def _on_control(self, msg: Control) -> None:
        now = self._steady_s()
        known = 1 <= msg.player <= self.mixer.num_players and self.mixer.received[msg.player - 1] > 0
        problem = self.mixer.offer(msg.player, msg.step, msg.u, now)
        if problem:
            self.get_logger().warning(problem, throttle_duration_sec=5.0)
            return
        if not known:
            self.get_logger().info(f"player {msg.player}: first control (step {msg.step})")
        if self.command_rate == 0:
            k = self.mixer.take_complete_step(every_player=not self.config.realtime)
            # Lockstep: only the newest state's step moves the robot (never a replayed one).
            if k is not None and (not self.lockstep or k == self.states_published - 1):
                self._publish_command(now, timeout=not self.lockstep)

    def _on_timer(self) -> None:
        now = self._steady_s()
        if (self.state_timeout > 0 and self._last_state_at is not None and not self.robot_silent
                and now - self._last_state_at > self.state_timeout):
            self.robot_silent = True
            self.robot_silences += 1
            self.get_logger().warning(
                f"no robot state on {self.resolve_topic_name(self.config.state_topic)} for {self.state_timeout:g} s: "
                "the command is zeroed until the robot speaks again")
            self._publish([0.0] * len(self.config.command_map))
        if self.command_rate > 0:
            self._publish_command(now)
            return
        if self.lockstep:
            # A stepped robot waits for its next command and does not move meanwhile: no zero
            # command (it would be a step of its own), and a slow player is only slow.
            return
        status = self.mixer.status(now)
        self._log_transitions(status)
        if status.newly_stale and self._last_command_nonzero:
            self._publish_command(now)

    def _publish_command(self, now: float, timeout: bool = True) -> None:
        u, status = self.mixer.command(now, timeout)
        if timeout:
            self._log_transitions(status)
        if self.robot_silent:
            u = np.zeros_like(u)
        self._publish(u)

    def _publish(self, u) -> None:
        msg = self.config.command_type()
        self.config.command_map.write(msg, u)
        if hasattr(msg, "header"):
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.config.command_frame_id
        self.command_pub.publish(msg)
        self.commands_published += 1
        self._last_command = np.asarray(u, dtype=float)
        self._last_command_nonzero = bool(any(u))

    def _log_transitions(self, status) -> None:
        for p in status.newly_stale:
            self.get_logger().warning(
                f"player {p}: no control for {self.config.control_timeout:g} s, its command components are zeroed")
        for p in status.newly_fresh:
            self.get_logger().info(f"player {p}: controls again")

    def _steady_s(self) -> float:
        return self.steady.now().nanoseconds * 1e-9

    def on_stop(self, spin_once, stop) -> None:
        """graph.process, at the end, the context still up: the zero command."""
        self.stop()

    def stop(self) -> None:
        """Zero the robot's command (waiting up to STOP_ACK_TIMEOUT for acknowledgement), log the counters."""
        if self.commands_published:
            self._publish([0.0] * len(self.config.command_map))
            # Sent at once; reliable readers acknowledge with DDS heartbeats only, so this
            # bounded wait mostly gives a lost sample the chance of a repair.
            self.command_pub.wait_for_all_acked(STOP_ACK_TIMEOUT)
        self.get_logger().info(self.summary())

    def summary(self) -> str:
        players = "; ".join(
            f"player {i + 1}: {self.mixer.received[i]} controls, {self.mixer.stale_events[i]} stale"
            + (", missing" if i + 1 in self.mixer.missing else "")
            for i in range(self.mixer.num_players))
        late = (f"late samples {self.late.total}/{self.late.taken} (by player {self.late.by_player}); "
                if self.config.realtime else "")
        return (f"states {self.states_published} published, {self.states_rejected} rejected, {late}robot silent "
                f"{self.robot_silences} times; "
                f"commands {self.commands_published}; controls rejected {self.mixer.rejected}; {players}")


def main(args=None) -> None:
    run_node(RobotBridge, args, "robot_bridge")


if __name__ == "__main__":
    main()
