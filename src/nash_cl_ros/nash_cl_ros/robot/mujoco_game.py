"""A game on the simulated robot in one process: what the lockstep graph of ``run_robot.sh``
computes (mujoco_robot, robot_bridge, the players, the coordinator), step for step, without
DDS. The measurements of docs/robots.md and their tests run it; ``test_mujoco_game`` holds it
equal to a graph run.

Per sample k, as in the graph: the robot's joint state x_k (positions then velocities of the
joints, the bridge's ``state_fields`` of the example) at t_k (its stamp), every player observes
it with the efforts applied over the period before, sends u_i(x_k), and learns over it with the
bundle of step k (``PlayerAgent.learn``: run.sample_period / run.time_step Euler steps of the
laws, one at the default sample period); the bridge clips the stacked command to
``command_limit``, the robot clips it to its ctrlrange, holds it and steps ``substeps`` model
timesteps, which is the sample period: a robot slower than the learning step (a 20 ms model
timestep with a 1 ms run.time_step, run.sample_period 0.02) is sampled at its own rate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.runs.agents import PlayerAgent
from ..core.config.sections import GameConfig
from .mujoco_sim import RobotSettings, SimulatedRobot, check_sample_period


@dataclass
class RobotRun:
    critic: np.ndarray  # (N, p)
    actor: np.ndarray  # (N, p)
    theta_hat: list  # per player, or None
    states: np.ndarray  # (K + 1, n)
    applied: np.ndarray  # (K + 1, sum m): applied over the step before (row 0: zeros)
    critic_history: np.ndarray  # (K // record_every + 1, N, p)
    statuses: list | None = None  # per player, its identifier's final IdentifierStatus (None: it knows f)


def stamp_time(t: float) -> int:
    """The robot's stamp of simulated time t, in nanoseconds (as mujoco_robot writes it)."""
    sec = int(t)
    return sec * 1000000000 + min(int(round((t - sec) * 1e9)), 999999999)


def play_lockstep(config: GameConfig, robot: RobotSettings, steps: int, command_limit: float = 0.0,
                  record_every: int = 100) -> RobotRun:
    """``steps`` lockstep samples of the game ``config`` on the robot ``robot``."""
    sim = SimulatedRobot(robot)
    check_sample_period(sim.timestep * robot.substeps, robot.substeps, sim.timestep, config.run.sample_period,
                        config.run.time_step)
    game = config.game.build()
    players = [PlayerAgent(config, i, game) for i in range(game.num_players)]
    applied = np.zeros(0)
    first_ns = None
    states, applieds, history = [], [], []
    for k in range(steps + 1):
        q, v, _ = sim.joint_state()
        x = np.concatenate([q, v])
        ns = stamp_time(sim.time)
        first_ns = ns if first_ns is None else first_ns
        t = (ns - first_ns) * 1e-9
        states.append(x)
        applieds.append(applied if applied.size else np.zeros(sum(game.input_dims)))
        if k % record_every == 0:
            history.append(np.array([p.learning.critic[0] for p in players]))
        if k == steps:
            break
        for p in players:
            p.observe(k, x, applied, t)
        u = np.concatenate([p.control(x, t) for p in players])
        bundle = np.array([p.actor_weights for p in players])
        for p in players:
            p.learn(bundle, diagnostics=False)
        if command_limit > 0:
            u = np.clip(u, -command_limit, command_limit)
        sim.command(u, sim.time)
        applied = sim.held.copy()
        sim.step(robot.substeps)
    return RobotRun(
        critic=np.array([p.learning.critic[0] for p in players]),
        actor=np.array([p.learning.actor[0] for p in players]),
        theta_hat=[None if p.identifier is None else p.identifier.theta.copy() for p in players],
        states=np.array(states), applied=np.array(applieds), critic_history=np.array(history),
        statuses=[None if p.identifier is None else p.identifier.status() for p in players])
