"""bench core: simulate's learning step against its floor (core_floor.py: the same arithmetic with
nothing around it) for the default game and the arm, f known and identified; the identifier's
sample against its kernels alone; the speed of simulate with its recording; and how a step's
cost grows with the number of players and of extrapolation points. Ratios are measured in
this one run; absolute times are context only (this machine is shared and noisy)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..core.learning import naive
from ..core.learning.identifier import AUTO_REGULARISATION, Identifier
from ..core.config.sections import GameConfig, load_params_file, read_params_file
from ..core.config.generated import lq_game_config
from ..core.runs.assemble import build_identifier
from ..core.runs.simulator import Simulator, initial_learner_state
from .core_floor import identifier_floor, laws_floor

DEFAULT_CONFIG = Path(__file__).resolve().parents[4] / "config" / "two_player.yaml"
ARM_CONFIG = DEFAULT_CONFIG.with_name("robot_two_link_arm.yaml")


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


def _without_identifier(path) -> "GameConfig":
    """The params file's game with every player knowing f (its identifiers off)."""
    shared, nodes = read_params_file(path)
    for node in nodes.values():
        identifier = node.get("learner", {}).get("identifier")
        if identifier is not None:
            identifier["enabled"] = False
    return GameConfig.from_sections(shared, nodes, source=str(path))


def _recorded_samples(config, steps: int):
    """The identifier's data of ``steps`` steps of ``config`` in simulate: every call of
    Identifier.observe, its arguments as given."""
    calls = []
    observe = Identifier.observe

    def record(self, *args, **kwargs):
        calls.append((args, kwargs))
        return observe(self, *args, **kwargs)

    Identifier.observe = record
    try:
        Simulator(config).run(duration=steps * config.run.time_step, record_every=10 ** 9)
    finally:
        Identifier.observe = observe
    return calls


def _identifier_cost(config, steps: int, rounds: int) -> tuple[float, float]:
    """(seconds a sample of Identifier.observe + advance, of its kernels alone), best of
    ``rounds``, replaying the samples of one identifier of a simulate run of ``config``."""
    calls = _recorded_samples(config, steps)
    simulator = Simulator(config)
    settings = config.players[0].identifier
    best = np.inf
    for _ in range(rounds):
        identifier = build_identifier(config, simulator.game, 0, simulator.learner, simulator.input_basis)
        h = config.run.time_step
        started = time.perf_counter()
        for args, kwargs in calls:
            identifier.observe(*args, **kwargs)
            identifier.advance(h)
        best = min(best, (time.perf_counter() - started) / len(calls))
    samples = []
    for args, kwargs in calls:
        state, regressor, input_term, next_state = args[0], args[1], args[2], args[3]
        following = kwargs.get("next_regressor", args[5] if len(args) > 5 else None)
        if following is not None and settings.quadrature == "trapezoid":
            regressor = 0.5 * (regressor + following)
        samples.append((state, regressor, input_term, next_state))
    floor = min(identifier_floor(samples, identifier.window_samples, config.run.time_step, settings.step_fraction,
                                 AUTO_REGULARISATION) for _ in range(rounds))
    return best, floor


def _step_table(rows, steps: int, repeats: int) -> bool:
    """Print simulate's step against the floor's for each (name, config, the identifier's floor
    a sample or 0); False if a run failed."""
    print(f"{'a learning step':<48} | {'simulate':>12} | {'floor':>12} | simulate / floor")
    for name, config, identifier_floor_s in rows:
        trajectory = Simulator(config).run(duration=steps * config.run.time_step, record_every=10 ** 9)
        if trajectory.diverged is not None:
            print(f"bench core: {name} left its bounds ({trajectory.diverged}); no figure for it", file=sys.stderr)
            return False
        ours = min(_step_cost(config, steps, 1) for _ in range(repeats))
        floor = min(laws_floor(config, steps) for _ in range(repeats)) + identifier_floor_s
        print(f"{name:<48} | {ours * 1e6:9.1f} us | {floor * 1e6:9.1f} us | {ours / floor:6.2f}x (target <= 2x)")
    return True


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
    print(f"simulate, default game ({config.source}), with its recording every {config.run.record_every} steps: "
          f"{1 / user:.0f} steps/s ({user * 1e6:.1f} us/step; {full.steps} steps of {config.run.time_step * 1e3:g} ms in "
          f"{full.wall_time_s:.3f} s wall, {full.steps * config.run.time_step / full.wall_time_s:.1f}x faster than real time; "
          f"best of 3; config loading and the summary table not counted)")
    steps, repeats = (500, 3) if quick else (2000, 5)
    print(f"\nsimulate's Euler step without its recording against the floor (one compiled call of the laws and "
          f"the Euler step, f and g from the model; core_floor.py), {steps} steps from x(0), best of {repeats}")
    identified = load_params_file(ARM_CONFIG)
    sample, sample_floor = _identifier_cost(identified, steps, repeats)
    rows = [(f"default game ({DEFAULT_CONFIG.name})", config, 0.0),
            ("arm, f known (2 players, p = 10, 100 points)", _without_identifier(ARM_CONFIG), 0.0),
            ("arm, f identified (one shared identifier)", identified, sample_floor)]
    if not _step_table(rows, steps, repeats):
        return 1
    print(f"{'the arm identifier, a sample (observe + advance)':<48} | {sample * 1e6:9.1f} us | "
          f"{sample_floor * 1e6:9.1f} us | {sample / sample_floor:6.2f}x")
    loop = _naive_step_cost(config, 50 if quick else 200)
    vectorised = _step_cost(config, steps, 3)
    print(f"\nthe default game's step with the per-point loop laws (core/learning/naive.py): {loop * 1e6:.1f} us, "
          f"{loop / vectorised:.0f}x the compiled step")
    players, points = (2, 4, 8), (25, 100, 400)
    steps = 300 if quick else 1000
    print(f"\nstep cost [us] of an N-player LQ game (n = 2, p = 3), {steps} steps, best of 3")
    print(f"{'players':>8} | " + " | ".join(f"M = {m:>3}" for m in points) + " | M=400 / M=25")
    for n_players in players:
        costs = [_step_cost(lq_game_config(n_players, 2, m), steps, 3) * 1e6 for m in points]
        print(f"{n_players:>8} | " + " | ".join(f"{c:7.1f}" for c in costs) + f" | {costs[-1] / costs[0]:10.2f}")
    print("(a cost linear in M would give M=400 / M=25 = 16 at most; a fixed per-step overhead makes it smaller)")
    return 0
