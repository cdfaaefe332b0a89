"""A MuJoCo model as a ros2_control-like robot, apart from the node: settings, stepping,
command holding, clipping and timeout, seeded sensor noise, and the model's linearisation.

What a ros2_control robot exposes on the wire, reproduced by ``mujoco_robot_node``:
``joint_state_broadcaster`` -> ``sensor_msgs/JointState`` (name, position, velocity, effort)
and an ``effort_controllers/JointGroupEffortController`` <- ``std_msgs/Float64MultiArray``,
one effort per joint in the order of its ``joints`` parameter. Nothing here creates a node:
times are plain seconds and messages plain sequences.

Also here, because they need MuJoCo and ``core`` may not import it: the continuous-time
linearisation ``x' = A x + B u`` about a state (x = (q, q'), central differences of
``mj_forward``'s accelerations; B from the mass matrix, ``M(q)^-1`` times each actuator's
joint-space force per unit control) and a rollout of state-feedback policies on the model
itself, with each player's cost integral.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ..core.errors import ConfigError

MODES = ("lockstep", "realtime")
MAX_JOINTS = 1000


def _mujoco():
    import mujoco  # a pinned dependency (requirements.txt); imported where a model is built

    return mujoco


@dataclass(frozen=True)
class RobotSettings:
    """The simulated robot's parameters, validated once (``from_values``)."""

    model_file: str
    joints: tuple  # the controller's joints: command order; also the published names
    controller: str = "effort_controller"  # commands on <controller>/commands
    joint_states_topic: str = "joint_states"
    publish_rate: float = 200.0  # Hz of joint_states in realtime
    command_timeout: float = 0.5  # s; the held command is zeroed when older (realtime)
    noise_std: float = 0.0  # standard deviation added to published positions and velocities
    noise_seed: int = 0
    mode: str = "lockstep"
    substeps: int = 1  # lockstep: model timesteps per command
    initial_positions: tuple = ()  # () = the model's qpos0
    initial_velocities: tuple = ()  # () = zeros
    expected_subscribers: int = 1  # lockstep: subscribers of joint_states to wait for before the first

    @classmethod
    def from_values(cls, values: dict) -> "RobotSettings":
        """From the node's parameter values; ConfigError naming the parameter otherwise."""
        model_file = values.get("model_file")
        if not isinstance(model_file, str) or not model_file.strip():
            raise ConfigError("model_file", f"must name an MJCF model file, got {model_file!r}")
        joints = values.get("joints")
        if not isinstance(joints, (list, tuple)) or not joints or not all(isinstance(j, str) and j.strip() for j in joints):
            raise ConfigError("joints", f"must be a non-empty list of joint names, got {joints!r}")
        if len(joints) > MAX_JOINTS or len(set(joints)) != len(joints):
            raise ConfigError("joints", f"must name each joint once (at most {MAX_JOINTS}), got {list(joints)}")
        mode = values.get("mode", cls.mode)
        if mode not in MODES:
            raise ConfigError("mode", f"must be lockstep or realtime, got {mode!r}")

        def number(name, low, strict):
            value = values.get(name, getattr(cls, name))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or (value <= low if strict else value < low):
                raise ConfigError(name, f"must be a finite number {'>' if strict else '>='} {low:g}, got {value!r}")
            return float(value)

        def integer(name, low, high):
            value = values.get(name, getattr(cls, name))
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(name, f"must be an integer in {low}..{high}, got {value!r}")
            return value

        def vector(name):
            value = values.get(name) or ()
            try:
                array = np.asarray(value, dtype=float).ravel()
            except (TypeError, ValueError):
                raise ConfigError(name, f"must be a list of numbers, got {value!r}") from None
            if array.size and array.size != len(joints):
                raise ConfigError(name, f"needs one value per joint ({len(joints)}), got {array.size}")
            if not np.all(np.isfinite(array)):
                raise ConfigError(name, f"has non-finite values: {array.tolist()}")
            return tuple(array.tolist())

        controller = values.get("controller", cls.controller)
        if not isinstance(controller, str) or not controller.strip():
            raise ConfigError("controller", f"must be a controller name, got {controller!r}")
        topic = values.get("joint_states_topic", cls.joint_states_topic)
        if not isinstance(topic, str) or not topic.strip():
            raise ConfigError("joint_states_topic", f"must be a topic name, got {topic!r}")
        return cls(
            model_file=model_file.strip(), joints=tuple(j.strip() for j in joints), controller=controller.strip(),
            joint_states_topic=topic.strip(), publish_rate=number("publish_rate", 0.0, True),
            command_timeout=number("command_timeout", 0.0, True), noise_std=number("noise_std", 0.0, False),
            noise_seed=integer("noise_seed", 0, 2 ** 63 - 1), mode=mode, substeps=integer("substeps", 1, 10 ** 6),
            initial_positions=vector("initial_positions"), initial_velocities=vector("initial_velocities"),
            expected_subscribers=integer("expected_subscribers", 0, 10000),
        )

    @property
    def command_topic(self) -> str:
        return f"{self.controller}/commands"


def load_model(path: str, parameter: str = "model_file"):
    """The MjModel of an MJCF (or binary MJB) file; ConfigError with MuJoCo's first line otherwise."""
    mujoco = _mujoco()
    if not os.path.isfile(path):
        raise ConfigError(parameter, f"no model file {path!r}")
    try:
        if path.endswith(".mjb"):
            return mujoco.MjModel.from_binary_path(path)
        return mujoco.MjModel.from_xml_path(path)
    except Exception as exc:  # noqa: BLE001 - MuJoCo raises ValueError with a multi-line message
        first = str(exc).strip().splitlines()
        raise ConfigError(parameter, f"invalid model {path!r}: {first[0] if first else type(exc).__name__}") from None


class JointMap:
    """The named joints of a model: their qpos/qvel addresses and the actuator on each."""

    def __init__(self, model, joints: Sequence[str], parameter: str = "joints"):
        mujoco = _mujoco()
        self.names = tuple(joints)
        known = [model.joint(j).name for j in range(model.njnt)]
        qpos, qvel, actuators = [], [], []
        for name in self.names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ConfigError(parameter, f"unknown joint {name!r}; the model's joints: {', '.join(known) or 'none'}")
            if int(model.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ConfigError(parameter, f"joint {name!r} is not a hinge or slide joint (one position, one velocity)")
            driving = [a for a in range(model.nu)
                       if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) and model.actuator_trnid[a, 0] == jid]
            if len(driving) != 1:
                raise ConfigError(parameter, f"joint {name!r} has {len(driving)} actuators, needs exactly one "
                                             f"(the model's actuators: {', '.join(model.actuator(a).name for a in range(model.nu)) or 'none'})")
            qpos.append(model.jnt_qposadr[jid])
            qvel.append(model.jnt_dofadr[jid])
            actuators.append(driving[0])
        self.qpos = np.array(qpos)
        self.qvel = np.array(qvel)
        self.actuators = np.array(actuators)
        low = np.full(len(self.names), -np.inf)
        high = np.full(len(self.names), np.inf)
        for k, a in enumerate(actuators):
            if model.actuator_ctrllimited[a]:
                low[k], high[k] = model.actuator_ctrlrange[a]
        self.ctrl_low, self.ctrl_high = low, high


class SimulatedRobot:
    """One MuJoCo model stepped at its own timestep, commanded like a JointGroupEffortController.

    ``command(values, now)`` holds a command (clipped to the actuators' ctrlrange);
    ``step(count, now)`` steps the model with the held command, zero once it is older than
    ``command_timeout`` (a controller's safety); ``joint_state()`` is what joint_states carries.
    """

    def __init__(self, settings: RobotSettings):
        mujoco = self._mj = _mujoco()
        self.settings = settings
        self.model = load_model(settings.model_file)
        self.data = mujoco.MjData(self.model)
        self.joints = JointMap(self.model, settings.joints)
        if settings.initial_positions:
            self.data.qpos[self.joints.qpos] = settings.initial_positions
        if settings.initial_velocities:
            self.data.qvel[self.joints.qvel] = settings.initial_velocities
        mujoco.mj_forward(self.model, self.data)
        self.timestep = float(self.model.opt.timestep)
        self.held = np.zeros(len(settings.joints))  # the last command, clipped
        self.held_at: Optional[float] = None
        self.steps = 0
        self.commands = 0
        self.clipped = 0  # commands with at least one component clipped
        self.rejected = 0  # commands of the wrong length or not finite
        self.timeouts = 0  # times the held command was zeroed for age
        self._timed_out = False
        self._noise = np.random.default_rng(settings.noise_seed) if settings.noise_std > 0 else None

    @property
    def time(self) -> float:
        return float(self.data.time)

    def command(self, values, now: float) -> Optional[str]:
        """Hold ``values`` (one effort per joint, the controller's order) from ``now`` (s).
        None if taken, else why it was refused (the held command is then unchanged)."""
        u = np.asarray(values, dtype=float).ravel()
        if u.shape != self.held.shape:
            self.rejected += 1
            return f"command has {u.size} values, the controller has {self.held.size} joints"
        if not np.all(np.isfinite(u)):
            self.rejected += 1
            return f"command is not finite: {u.tolist()}"
        clipped = np.clip(u, self.joints.ctrl_low, self.joints.ctrl_high)
        self.clipped += int(not np.array_equal(clipped, u))
        self.held, self.held_at = clipped, float(now)
        self.commands += 1
        if self._timed_out:
            self._timed_out = False
        return None

    def applied(self, now: float) -> np.ndarray:
        """The efforts applied at ``now``: the held command, or zero once older than the timeout."""
        if self.held_at is None:
            return np.zeros_like(self.held)
        if now - self.held_at > self.settings.command_timeout:
            if not self._timed_out:
                self._timed_out = True
                self.timeouts += 1
            return np.zeros_like(self.held)
        return self.held

    def step(self, count: int = 1, now: Optional[float] = None) -> None:
        """``count`` model timesteps with the applied efforts (``now`` None: the held command, no timeout)."""
        self.data.ctrl[self.joints.actuators] = self.held if now is None else self.applied(now)
        for _ in range(count):
            self._mj.mj_step(self.model, self.data)
        self.steps += count

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, effort) of the joints, noise added to the first two. The effort
        is the actuator force on the joint (the command after clipping)."""
        position = self.data.qpos[self.joints.qpos].copy()
        velocity = self.data.qvel[self.joints.qvel].copy()
        effort = self.data.actuator_force[self.joints.actuators].copy()
        if self._noise is not None:
            position += self._noise.normal(0.0, self.settings.noise_std, position.size)
            velocity += self._noise.normal(0.0, self.settings.noise_std, velocity.size)
        return position, velocity, effort


@dataclass(frozen=True)
class Linearisation:
    """x' = A x + sum_i B[:, i] u_i about (q*, q'* = 0, u = 0), x = (q, q') of the named joints."""

    A: np.ndarray  # (2n, 2n)
    B: np.ndarray  # (2n, n): column k = actuator of joints[k]
    mass_matrix: np.ndarray  # M(q*) restricted to the joints' dofs
    joints: tuple
    position: np.ndarray  # q*


def linearise(model, joints: Sequence[str], position=None, eps: float = 1e-6) -> Linearisation:
    """Continuous-time linearisation of ``model`` at q* (default qpos0), q' = 0, u = 0.

    A: central differences of ``mj_forward``'s qacc in q and q' (step ``eps``). B: the inverse
    mass matrix times each joint actuator's joint-space force per unit control (its moment;
    ``mj_solveM``), so g_i = [0; M(q*)^-1 tau_i]. Only the named joints move; the model's
    other degrees of freedom (if any) are held at qpos0."""
    mujoco = _mujoco()
    jmap = JointMap(model, joints)
    data = mujoco.MjData(model)
    q0 = data.qpos.copy() if position is None else None
    if position is not None:
        data.qpos[jmap.qpos] = position
        q0 = data.qpos.copy()
    n = len(jmap.names)

    def qacc(dq, dv):
        data.qpos[:] = q0
        data.qpos[jmap.qpos] += dq
        data.qvel[:] = 0.0
        data.qvel[jmap.qvel] = dv
        data.ctrl[:] = 0.0
        mujoco.mj_forward(model, data)
        return data.qacc[jmap.qvel].copy()

    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    for j in range(2 * n):
        e = np.zeros(2 * n)
        e[j] = eps
        A[n:, j] = (qacc(e[:n], e[n:]) - qacc(-e[:n], -e[n:])) / (2 * eps)
    qacc(np.zeros(n), np.zeros(n))  # the equilibrium: mass matrix and moments there
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    B = np.zeros((2 * n, n))
    for k, a in enumerate(jmap.actuators):
        data.ctrl[:] = 0.0
        data.ctrl[a] = 1.0
        mujoco.mj_fwdActuation(model, data)
        force = data.qfrc_actuator.copy()  # tau for unit control, (nv,)
        solved = np.zeros(model.nv)
        mujoco.mj_solveM(model, data, solved.reshape(1, -1), force.reshape(1, -1))
        B[n:, k] = solved[jmap.qvel]
    mass = full[np.ix_(jmap.qvel, jmap.qvel)]
    return Linearisation(A, B, mass, tuple(jmap.names), np.asarray(q0[jmap.qpos]))


def rollout_costs(model, joints: Sequence[str], policy: Callable[[np.ndarray], np.ndarray], x0, duration: float,
                  state_costs, input_costs, input_dims) -> tuple[np.ndarray, np.ndarray]:
    """Roll ``model`` forward with u = policy(x) (x = (q, q') of the joints, u stacked
    u_1..u_N, held over each model timestep and clipped to ctrlrange), from x0 for ``duration``
    seconds; returns (J_i for each player: the integral of x'Q_i x + sum_j u_j'R_ij u_j,
    rectangle rule at the model timestep; the final state)."""
    mujoco = _mujoco()
    jmap = JointMap(model, joints)
    data = mujoco.MjData(model)
    n = len(jmap.names)
    x0 = np.asarray(x0, dtype=float)
    data.qpos[jmap.qpos] = x0[:n]
    data.qvel[jmap.qvel] = x0[n:]
    mujoco.mj_forward(model, data)
    h = float(model.opt.timestep)
    offsets = np.concatenate([[0], np.cumsum(input_dims)])
    costs = np.zeros(len(state_costs))
    for _ in range(int(round(duration / h))):
        x = np.concatenate([data.qpos[jmap.qpos], data.qvel[jmap.qvel]])
        u = np.clip(policy(x), jmap.ctrl_low, jmap.ctrl_high)
        for i, Q in enumerate(state_costs):
            costs[i] += h * (x @ Q @ x + sum(u[offsets[j]:offsets[j + 1]] @ input_costs[i][j] @ u[offsets[j]:offsets[j + 1]]
                                             for j in range(len(input_dims))))
        data.ctrl[jmap.actuators] = u
        mujoco.mj_step(model, data)
    return costs, np.concatenate([data.qpos[jmap.qpos], data.qvel[jmap.qvel]])


def check_sample_period(period: float, substeps: int, timestep: float, sample_period, time_step) -> None:
    """Lockstep: a command a sample, so the robot's sample period (its model timestep x substeps)
    is the players' run.sample_period (default run.time_step): refused otherwise, or the learning
    laws would take the wrong number of steps a sample."""
    expected = sample_period or time_step
    if expected and abs(period - expected) > 1e-9 * expected:
        raise ConfigError("run.sample_period", f"must be the robot's sample period, its model timestep {timestep:g} s x "
                                               f"substeps {substeps} = {period:g} s, got {expected:g} s"
                                               + ("" if sample_period else " (run.time_step; set run.sample_period)"))
