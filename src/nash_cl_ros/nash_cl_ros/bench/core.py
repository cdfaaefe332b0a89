"""bench core: simulated steps per wall second of the monolithic simulator, and how a step's
cost grows with the number of players and of extrapolation points. Ratios are measured in
this one run; absolute times are context only (this machine is shared and noisy)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..core.learning import naive
from ..core.config.sections import load_params_file
from ..core.config.generated import lq_game_config
from ..core.runs.simulator import Simulator, initial_learner_state

DEFAULT_CONFIG = Path(__file__).resolve().parents[4] / "config" / "two_player.yaml"
UNKNOWN_DRIFT_CONFIG = DEFAULT_CONFIG.with_name("two_player_unknown_drift.yaml")


def _step_cost(config, steps: int, repeats: int) -> float:
    """Best-of-repeats wall seconds per simulated step."""
    simulator = Simulator(config)
    best = np.inf
    for _ in range(repeats):
        trajectory = simulator.run(duration=steps * config.run.time_step, record_every=10 ** 9)
        best = min(best, trajectory.wall_time_s / steps)
    return best


def _naive_step_cost(config, steps: int) -> float:
    """The same Euler step with the per-point loop laws of core/learning/naive.py."""
    simulator = Simulator(config)
    game = simulator.game
    gains = [s.gains for s in config.players]
    points = [s.extrapolation.build(game.state_dim) for s in config.players]
    x = np.array(config.run.initial_state, float)
    s = initial_learner_state(config)
    critic, gamma, actor = s.critic.copy(), s.gamma.copy(), s.actor.copy()
    h = config.run.time_step
    started = time.perf_counter()
    for _ in range(steps):
        controls = game.controls(x, actor)
        d_critic, d_gamma, d_actor = naive.rates(game, gains, points, x, critic, gamma, actor)
        terms = game.point_terms(x[None])
        x = x + h * game.state_derivative(terms, game.pad_controls(controls))
        critic, gamma, actor = critic + h * d_critic, gamma + h * d_gamma, actor + h * d_actor
    return (time.perf_counter() - started) / steps


def _identifier_cost(config, steps: int, rounds: int) -> None:
    """The default game with every player identifying f against the same game with f known,
    alternating the two so that both see the same machine load; best of ``rounds`` each."""
    unknown = load_params_file(UNKNOWN_DRIFT_CONFIG)
    known_cost, identifier_cost = np.inf, np.inf
    for _ in range(rounds):
        known_cost = min(known_cost, _step_cost(config, steps, 1))
        identifier_cost = min(identifier_cost, _step_cost(unknown, steps, 1))
    print(f"\nunknown drift ({UNKNOWN_DRIFT_CONFIG.name}: each player's identifier on), {steps} steps from x(0), "
          f"best of {rounds} alternating runs")
    print(f"  f known:           {1 / known_cost:10.0f} steps/s  ({known_cost * 1e6:7.1f} us/step)")
    print(f"  identifier on:     {1 / identifier_cost:10.0f} steps/s  ({identifier_cost * 1e6:7.1f} us/step)")
    print(f"  step cost identifier / known: {identifier_cost / known_cost:.2f}x (target <= 1.3x)")


def run(args) -> int:
    quick = getattr(args, "quick", False)
    config = load_params_file(DEFAULT_CONFIG)
    print(f"# bench core ({'quick' if quick else 'full'})")
    # The headline: what a user of `simulate` gets, its own loop with its recording (a sample
    # every run.record_every steps), best of 3 runs of the default game.
    simulator = Simulator(config)
    runs = [simulator.run(duration=1.0 if quick else None) for _ in range(3)]
    full = min(runs, key=lambda r: r.wall_time_s)
    user = full.wall_time_s / full.steps
    vectorised = _step_cost(config, 2000 if quick else 5000, 3)
    loop = _naive_step_cost(config, 50 if quick else 200)
    print(f"simulate, default game ({config.source}), with its recording every {config.run.record_every} steps: "
          f"{1 / user:.0f} steps/s ({user * 1e6:.1f} us/step; {full.steps} steps of {config.run.time_step * 1e3:g} ms in "
          f"{full.wall_time_s:.3f} s wall, {full.steps * config.run.time_step / full.wall_time_s:.1f}x faster than real time; "
          f"best of 3; config loading and the summary table not counted)")
    print(f"  without the recording (the step alone): {1 / vectorised:10.0f} steps/s  ({vectorised * 1e6:7.1f} us/step)")
    print(f"  without the recording, per-point loop (core/learning/naive.py): {1 / loop:6.0f} steps/s  ({loop * 1e6:7.1f} us/step)")
    print(f"  speed-up vectorised / loop, both without the recording: {loop / vectorised:.0f}x")
    _identifier_cost(config, 1000 if quick else 3000, 3 if quick else 5)
    players, points = (2, 4, 8), (25, 100, 400)
    steps = 300 if quick else 1000
    print(f"\nstep cost [us] of an N-player LQ game (n = 2, p = 3), {steps} steps, best of 3")
    print(f"{'players':>8} | " + " | ".join(f"M = {m:>3}" for m in points) + " | M=400 / M=25")
    for n_players in players:
        costs = [_step_cost(lq_game_config(n_players, 2, m), steps, 3) * 1e6 for m in points]
        print(f"{n_players:>8} | " + " | ".join(f"{c:7.1f}" for c in costs) + f" | {costs[-1] / costs[0]:10.2f}")
    print("(a cost linear in M would give M=400 / M=25 = 16 at most; a fixed per-step overhead makes it smaller)")
    return 0
