"""mujoco_robot: a MuJoCo model behind the topics of a ros2_control robot.

joint_states (sensor_msgs/JointState: the configured joints' name, position, velocity, effort)
<controller>/commands (std_msgs/Float64MultiArray: one effort per joint, the `joints` order)

lockstep: publishes the state at t = 0 once `expected_subscribers` readers of joint_states are
matched, then steps `substeps` model timesteps per command and publishes /clock and the new
joint state, so the whole run follows simulated time and is reproducible. Those timesteps span
the robot's sample period, which must be the players' run.sample_period (default run.time_step).
realtime: steps the model at its own timestep against the wall clock, publishes joint_states
at `publish_rate`, holds the last command and zeroes it after `command_timeout`; at each tick
it first takes every command that has arrived (as a ros2_control hardware interface reads its
command at write()), dispatched by the executor or not.
The pure part (settings, clipping, timeout, noise) is ``nash_cl_ros.robot.mujoco_sim``.
"""
from __future__ import annotations

import os
import sys
import time

from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..core.errors import ConfigError
from ..graph import topics
from ..graph.messages import take_pending
from ..graph.params import declare_node_parameter
from ..graph.process import run_node
from .mujoco_sim import RobotSettings, SimulatedRobot, check_sample_period

# name -> (default or type if unset, description)
PARAMETERS = {
    "model_file": (Parameter.Type.STRING, "MJCF model file (relative paths: from the current directory)"),
    "joints": (Parameter.Type.STRING_ARRAY, "the controller's joints, in command order (each with one actuator)"),
    "controller": ("effort_controller", "controller name: commands on <controller>/commands"),
    "joint_states_topic": ("joint_states", "topic of sensor_msgs/JointState"),
    "publish_rate": (0.0, "Hz of joint_states in realtime; 0 = run.control_rate, else 1 / run.sample_period, else "
                          "1 / run.time_step, else 200"),
    "command_timeout": (0.5, "s; realtime: the held command is zeroed when older"),
    "noise_std": (0.0, "standard deviation of the noise added to published positions and velocities"),
    "noise_seed": (0, "seed of that noise"),
    "mode": (Parameter.Type.STRING, "lockstep or realtime; unset = run.mode"),
    "substeps": (1, "lockstep: model timesteps per command"),
    "initial_positions": (Parameter.Type.DOUBLE_ARRAY, "q(0) of the joints; unset = the first half of run.initial_state"),
    "initial_velocities": (Parameter.Type.DOUBLE_ARRAY, "q'(0); unset = the second half of run.initial_state"),
    "expected_subscribers": (1, "lockstep: readers of joint_states to wait for before the first sample"),
    "run.mode": (Parameter.Type.STRING, "from the params file's /** section"),
    "run.initial_state": (Parameter.Type.DOUBLE_ARRAY, "from the params file's /** section"),
    "run.control_rate": (None, "from the params file's /** section (--control-rate)"),
    "run.time_step": (None, "from the params file's /** section"),
    "run.sample_period": (None, "from the params file's /** section: lockstep, the robot's sample period (model "
                                "timestep x substeps) must be it (default run.time_step)"),
}
FLOAT_PARAMETERS = ("publish_rate", "command_timeout", "noise_std", "run.control_rate", "run.time_step", "run.sample_period")
# What ros2_control's broadcaster and controllers use (the system default): reliable, volatile.
JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = JOINT_STATE_QOS
REPORT_PERIOD = 5.0  # s between "waiting for ..." lines


def resolve_model_file(path, search_dirs):
    """A relative model_file as given (the current directory), else beside a params file."""
    if not isinstance(path, str) or not path or os.path.isabs(path) or os.path.exists(path):
        return path
    for directory in search_dirs:
        candidate = os.path.join(directory, path)
        if os.path.exists(candidate):
            return candidate
    return path


def params_file_dirs(argv) -> list:
    """The directories of the --params-file arguments (relative model files are looked up there)."""
    return [os.path.dirname(os.path.abspath(argv[k + 1])) for k, arg in enumerate(argv[:-1]) if arg == "--params-file"]


class MujocoRobot(Node):
    """The simulated robot: joint_states out, <controller>/commands in."""

    def __init__(self, search_dirs=(), node_name: str = "mujoco_robot", **kwargs):
        super().__init__(node_name, **kwargs)
        values = {name: declare_node_parameter(self, name, default, description, read_only=False,
                                               dynamic_typing=name in FLOAT_PARAMETERS)
                  for name, (default, description) in PARAMETERS.items()}
        values["model_file"] = resolve_model_file(values.get("model_file"), search_dirs)
        values["mode"] = values.get("mode") or values.get("run.mode") or "lockstep"
        if not values.get("publish_rate"):
            step = values.get("run.sample_period") or values.get("run.time_step")
            values["publish_rate"] = values.get("run.control_rate") or (1.0 / step if step else 200.0)
        x0 = values.get("run.initial_state") or []
        joints = values.get("joints") or []
        if len(x0) == 2 * len(joints) and joints:
            values["initial_positions"] = values.get("initial_positions") or list(x0[:len(joints)])
            values["initial_velocities"] = values.get("initial_velocities") or list(x0[len(joints):])
        self.settings = settings = RobotSettings.from_values(values)
        self.robot = SimulatedRobot(settings)
        self.lockstep = settings.mode == "lockstep"
        if self.lockstep:
            check_sample_period(self.robot.timestep * settings.substeps, settings.substeps, self.robot.timestep,
                                values.get("run.sample_period"), values.get("run.time_step"))
        try:
            self.state_pub = self.create_publisher(JointState, settings.joint_states_topic, JOINT_STATE_QOS)
        except NameValidationException as exc:
            raise ConfigError("joint_states_topic", str(exc).splitlines()[0]) from None
        try:
            self.command_sub = self.create_subscription(Float64MultiArray, settings.command_topic, self._on_command,
                                                        COMMAND_QOS)
        except NameValidationException as exc:
            raise ConfigError("controller", str(exc).splitlines()[0]) from None
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS) if self.lockstep else None
        self.msg = JointState(name=list(settings.joints))
        self.published = 0
        self.started = False
        self._wall0 = None if self.lockstep else time.monotonic()  # realtime: the robot's time 0
        self._waiting_since = time.monotonic()
        self._last_report = self._waiting_since
        if self.lockstep:
            self._wait_timer = self.create_timer(0.01, self._try_start)
        else:
            self.create_timer(1.0 / settings.publish_rate, self._on_tick)
        self.get_logger().info(
            f"{settings.mode} MuJoCo robot {settings.model_file} (timestep {self.robot.timestep:g} s): joints "
            f"{list(settings.joints)}; JointState {self.state_pub.topic_name}"
            f"{'' if self.lockstep else ' at %g Hz' % settings.publish_rate}; Float64MultiArray "
            f"{self.resolve_topic_name(settings.command_topic)}, clipped to "
            f"{[[float(lo), float(hi)] for lo, hi in zip(self.robot.joints.ctrl_low, self.robot.joints.ctrl_high)]}"
            f"{', timeout %g s' % settings.command_timeout if not self.lockstep else ''}"
            f"{', noise %g (seed %d)' % (settings.noise_std, settings.noise_seed) if settings.noise_std else ''}")

    def _try_start(self) -> None:
        matched = self.state_pub.get_subscription_count()
        if matched < self.settings.expected_subscribers:
            now = time.monotonic()
            if now - self._last_report >= REPORT_PERIOD:
                self._last_report = now
                self.get_logger().info(f"waiting {now - self._waiting_since:.0f} s for {self.settings.expected_subscribers} "
                                       f"readers of {self.state_pub.topic_name}, {matched} matched")
            return
        self._wait_timer.cancel()
        self.started = True
        self._publish()

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = self._wall() if not self.lockstep else self.robot.time
        problem = self.robot.command(msg.data, now)
        if problem:
            self.get_logger().warning(f"refused a command: {problem}", throttle_duration_sec=5.0)
            return
        if self.lockstep and self.started:
            self.robot.step(self.settings.substeps)
            self._publish()

    def _wall(self) -> float:
        return time.monotonic() - self._wall0

    def _on_tick(self) -> None:
        for command, _ in take_pending(self.command_sub):  # the commands that arrived before this tick
            self._on_command(command)
        due = int(self._wall() / self.robot.timestep) - self.robot.steps
        if due > 0:
            self.robot.step(due, now=self._wall())
        self._publish()

    def _publish(self) -> None:
        position, velocity, effort = self.robot.joint_state()
        t = self.robot.time
        sec = int(t)
        nanosec = min(int(round((t - sec) * 1e9)), 999999999)
        msg = self.msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.position, msg.velocity, msg.effort = position.tolist(), velocity.tolist(), effort.tolist()
        if self.clock_pub is not None:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = sec, nanosec
            self.clock_pub.publish(clock)
        self.state_pub.publish(msg)
        self.published += 1

    def on_stop(self, spin_once, stop) -> None:
        """graph.process, at the end: the counters into the log."""
        self.get_logger().info(self.summary())

    def summary(self) -> str:
        r = self.robot
        return (f"t = {r.time:.3f} s after {r.steps} steps; joint states {self.published}; commands {r.commands} "
                f"({r.clipped} clipped, {r.rejected} refused); command timeouts {r.timeouts}")


def main(args=None) -> None:
    dirs = params_file_dirs(list(sys.argv if args is None else args))
    run_node(lambda: MujocoRobot(dirs), args, "mujoco_robot")


if __name__ == "__main__":
    main()
