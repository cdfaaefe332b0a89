"""The batched core (core/runs/batched.py) against the serial simulator, run by run."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from nash_cl_ros.core.runs.batched import BatchedRuns, batch_key, run_batch, run_serial
from nash_cl_ros.core.config.sections import ProbingSettings, load_params_file
from nash_cl_ros.core.analysis.references import ideal_weights

from support.diverging_game import write_diverging_game

CONFIG = Path(__file__).resolve().parents[2] / "config"


def _gains(config, player=None, **gains):
    players = list(config.players)
    for i in range(len(players)) if player is None else [player]:
        players[i] = dataclasses.replace(players[i], gains=dataclasses.replace(players[i].gains, **gains))
    return dataclasses.replace(config, players=tuple(players))


def _run(config, **run):
    return dataclasses.replace(config, run=dataclasses.replace(config.run, **run))


def _assert_same(batched, serial, rtol=1e-12):
    assert (batched.diverged is None) == (serial.diverged is None)
    assert batched.steps == serial.steps
    for name in ("critic", "actor", "gamma", "final_state"):
        a, b = getattr(batched, name), getattr(serial, name)
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * np.abs(b).max(), err_msg=name)
    if serial.diverged is not None:
        assert batched.diverged.time == serial.diverged.time and batched.diverged.what == serial.diverged.what
        return
    np.testing.assert_array_equal(batched.settled, serial.settled)
    np.testing.assert_allclose(batched.cx, serial.cx, rtol=1e-9)
    assert batched.cx_min == pytest.approx(serial.cx_min, rel=1e-9)
    np.testing.assert_allclose(batched.extrapolation_rms, serial.extrapolation_rms, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(batched.bellman_error, serial.bellman_error, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(batched.critic_below_time), np.isnan(serial.critic_below_time))
    np.testing.assert_allclose(batched.critic_below_time, serial.critic_below_time)


def test_runs_of_the_default_game_equal_serial_simulate():
    """Different gains, x(0) and probing in one batch; each equals its own Simulator.run."""
    base = load_params_file(CONFIG / "two_player.yaml", {"duration": 1.0})
    probing = ProbingSettings(0.3, (1.0, 3.7), 0.5)
    probed = dataclasses.replace(base, players=(dataclasses.replace(base.players[0], probing=probing), base.players[1]))
    configs = [base, _gains(base, 0, eta_a1=5.0), _gains(_gains(base, 1, beta=1.0), 0, eta_c1=2.0, nu=0.01),
               _run(base, initial_state=(0.5, -1.2)), probed]
    game = base.game.build()
    ideal = ideal_weights(base.game, game)
    batch = BatchedRuns(configs, game)
    assert batch.shared_points
    for config, outcome in zip(configs, batch.run(ideal, 0.05)):
        _assert_same(outcome, run_serial(config, ideal, 0.05))


def test_runs_with_their_own_extrapolation_points_equal_serial():
    """Three players, random points whose seeds differ per run: the per-run tables."""
    base = load_params_file(CONFIG / "three_player_lq.yaml", {"duration": 0.5})
    configs = []
    for offset in range(3):
        players = tuple(dataclasses.replace(p, extrapolation=dataclasses.replace(p.extrapolation, seed=p.extrapolation.seed + 7 * offset))
                        for p in base.players)
        configs.append(dataclasses.replace(base, players=players))
    game = base.game.build()
    ideal = ideal_weights(base.game, game)
    batch = BatchedRuns(configs, game)
    assert not batch.shared_points
    for config, outcome in zip(configs, batch.run(ideal)):
        _assert_same(outcome, run_serial(config, ideal))


def test_a_diverging_run_is_recorded_and_masked_out_while_the_others_go_on(tmp_path):
    """eta_a1 = 100 leaves |x| <= 100 at t = 2.2 s; the learning runs of the same batch finish
    as they do alone."""
    diverging = load_params_file(write_diverging_game(tmp_path / "d.yaml", eta_a1=100.0, duration=3.0))
    learning = load_params_file(write_diverging_game(tmp_path / "l.yaml", eta_a1=1.0, duration=3.0))
    configs = [learning, diverging, _run(learning, initial_state=(-0.5, 0.8))]
    game = learning.game.build()
    ideal = ideal_weights(learning.game, game)
    outcomes = BatchedRuns(configs, game).run(ideal)
    assert outcomes[1].diverged is not None and outcomes[1].diverged.time == pytest.approx(2.2)
    assert outcomes[1].bellman_error is None  # no results from a diverged run
    assert outcomes[0].finished and outcomes[2].finished
    for config, outcome in zip(configs, outcomes):
        _assert_same(outcome, run_serial(config, ideal))


def test_the_diverging_test_game_diverges_batched_as_serially(tmp_path):
    """eta_a1 = 10 diverges near t = 2.5 s, where the closed loop amplifies rounding by orders
    of magnitude (serially, x(0) moved by 1e-15 moves that time too): the verdict and what left
    its bounds agree, the time to within a few checks."""
    config = load_params_file(write_diverging_game(tmp_path / "d.yaml", duration=3.0))
    batched = BatchedRuns([config]).run()[0]
    serial = run_serial(config)
    assert batched.diverged is not None and serial.diverged is not None
    assert batched.diverged.what == serial.diverged.what
    assert abs(batched.diverged.time - serial.diverged.time) < 0.1


def test_runs_are_grouped_by_structure_and_the_rest_run_serially():
    base = load_params_file(CONFIG / "two_player.yaml", {"duration": 0.2})
    unknown = load_params_file(CONFIG / "two_player_unknown_drift.yaml", {"duration": 0.2})
    assert batch_key(unknown) is None and batch_key(_run(base, integrator="rk4")) is None
    assert batch_key(base) != batch_key(_run(base, duration=0.3))
    configs = [base, unknown, _run(base, duration=0.3), _gains(base, eta_a1=3.0), base.without_extrapolation()]
    outcomes = run_batch(configs)
    for config, outcome in zip(configs, outcomes):
        _assert_same(outcome, run_serial(config))
    assert outcomes[1].theta_hat is not None and outcomes[0].theta_hat is None
