import json
import math

import numpy as np
import pytest

from support.cli import run_cli
from support.diverging_game import DIVERGING_ETA_A1, LEARNING_ETA_A1, write_diverging_game
from support.paths import ROOT, TWO_PLAYER

from nash_cl_ros.core.learning import naive
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.runs.divergence import Divergence, RunBounds, STATE_BOUND_FACTOR
from nash_cl_ros.core.analysis.references import ideal_weights
from nash_cl_ros.core.runs.simulator import Simulator


def _naive_euler_escape(config, until: float):
    """The paper's laws as naive.rates writes them (a loop per player and point, G_j formed
    explicitly), by explicit Euler at run.time_step: the time |x| passes the default state
    bound, or None."""
    game = config.game.build()
    gains = [p.gains for p in config.players]
    points = [p.extrapolation.build(game.state_dim) for p in config.players]
    bound, h = RunBounds.of(config).state, config.run.time_step
    x = np.array(config.run.initial_state)
    critic = np.array([s.critic_initial for s in config.players])
    actor = np.array([s.actor_initial for s in config.players])
    gamma = np.stack([s.gamma_initial * np.eye(game.basis_size) for s in config.players])
    point_cache = {}  # the points' factors, which no weight changes, formed once
    for k in range(int(round(until / h))):
        terms = game.point_terms(x[None])
        xdot = game.state_derivative(terms, game.policy(terms, actor))
        d_critic, d_gamma, d_actor = naive.rates(game, gains, points, x, critic, gamma, actor, point_cache=point_cache)
        x, critic, gamma, actor = x + h * xdot, critic + h * d_critic, gamma + h * d_gamma, actor + h * d_actor
        if np.abs(x).max() > bound:
            return (k + 1) * h
    return None


@pytest.mark.slow
def test_the_diverging_game_diverges_in_an_independent_transcription_and_with_a_second_integrator(tmp_path):
    path = write_diverging_game(tmp_path / "d.yaml", DIVERGING_ETA_A1, duration=4.0)
    escape = _naive_euler_escape(load_params_file(path), 3.0)
    assert escape is not None and 2.0 < escape < 3.0, escape
    ours = Simulator(load_params_file(path)).run().diverged
    # Checked every 8 steps, and the escape is as sensitive as a diverging run is: x1(0) moved
    # by 1e-15 moves the transcription's escape by 10 ms (2.521 s to 2.511 s), so two correct
    # implementations that round differently escape some 10 ms apart.
    assert abs(ours.time - escape) <= 8e-3 + 0.02
    rk4 = Simulator(load_params_file(path, {"integrator": "rk4"})).run().diverged
    assert rk4 is not None and 2.0 < rk4.time < 3.5


def test_simulate_reports_the_divergence_as_an_outcome_with_its_time_quantity_and_bound(tmp_path):
    config = load_params_file(write_diverging_game(tmp_path / "d.yaml"))
    trajectory = Simulator(config).run()
    d = trajectory.diverged
    assert d is not None and d.what == "the state |x|_inf"
    assert d.bound == RunBounds.of(config).state == STATE_BOUND_FACTOR * 1.0  # x(0) and the box are 1
    assert d.value > d.bound and 1.5 < d.time < 3.5
    assert trajectory.time[-1] == pytest.approx(d.time)  # the samples end where it left its bounds
    assert not trajectory.settled.any()


def test_the_same_game_with_a_small_actor_gain_learns_its_coupled_riccati_solution(tmp_path):
    config = load_params_file(write_diverging_game(tmp_path / "l.yaml", LEARNING_ETA_A1))
    simulator = Simulator(config)
    trajectory = simulator.run(record_every=1000)
    assert trajectory.diverged is None and trajectory.settled.all()
    ideal = ideal_weights(config.game, simulator.game)
    for i in range(2):
        error = np.linalg.norm(trajectory.final_learner.critic[i] - ideal[i]) / np.linalg.norm(ideal[i])
        assert error <= 2e-2, f"player {i + 1}: {error:.3g}"


def test_simulate_command_gives_exit_1_one_line_and_the_diverged_object(tmp_path):
    path = write_diverging_game(tmp_path / "d.yaml", duration=4.0)
    out = tmp_path / "d.json"
    code, stdout, stderr = run_cli("simulate", "--config", path, "--json", out, "--quiet")
    assert code == 1, stderr
    assert stdout == ""  # no table of a diverged run
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("simulate: DIVERGED: diverged at t = ") and "eta_a1" in lines[0]
    document = json.loads(out.read_text())
    assert set(document["diverged"]) == {"time", "what", "value", "bound"}
    assert document["diverged"]["value"] > document["diverged"]["bound"] == 100.0


def test_a_finished_run_has_a_null_diverged_and_nash_gap_refuses_the_weights_of_a_diverged_one(tmp_path):
    good = tmp_path / "good.json"
    code, _, stderr = run_cli("simulate", "--config", TWO_PLAYER, "--duration", "0.2", "--json", good, "--quiet")
    assert code == 0, stderr
    assert json.loads(good.read_text())["diverged"] is None
    bad = tmp_path / "bad.json"
    document = json.loads(good.read_text())
    document["diverged"] = Divergence(1.5, "the state |x|_inf", 1e9, 200.0).as_dict()
    bad.write_text(json.dumps(document))
    code, stdout, stderr = run_cli("nash-gap", "--config", TWO_PLAYER, "--weights", bad)
    assert code == 1 and stdout == ""
    assert stderr.strip() == "nash-gap: DIVERGED: " + Divergence(1.5, "the state |x|_inf", 1e9, 200.0).line()


def test_a_time_step_the_laws_cannot_take_ends_as_a_divergence_of_the_weights_not_a_nan():
    config = load_params_file(TWO_PLAYER, {"time_step": 0.5, "duration": 200.0, "step_check": "warn"})
    trajectory = Simulator(config).run()
    d = trajectory.diverged
    assert d is not None and math.isfinite(d.time) and not d.value <= d.bound


def test_the_bounds_follow_the_game_and_the_run_parameters():
    config = load_params_file(TWO_PLAYER)
    bounds = RunBounds.of(config)
    assert bounds.state == STATE_BOUND_FACTOR * 2.0  # the extrapolation box [-2, 2]^2 beyond x(0) = [1, 1]
    assert bounds.weights == 1e6 * 3.0  # the initial weights 3
    assert np.array_equal(bounds.gamma, [1e5, 1e5])  # 10 Gamma_bar
    assert RunBounds.of(load_params_file(TWO_PLAYER, {"state_bound": 5.0, "weight_bound": 7.0})).state == 5.0
    assert RunBounds.of(load_params_file(TWO_PLAYER, {"weight_bound": 7.0})).weights == 7.0
    assert bounds.check_state(0.0, np.array([1.0, np.nan])).value == math.inf  # NaN fails
    critic = np.zeros((2, 3))
    gamma = np.zeros((2, 3, 3))
    gamma[1, 0, 0] = 2e5
    d = bounds.check_learning(2.0, critic, gamma, critic)
    assert d == Divergence(2.0, "player 2's least-squares gain |Gamma|_max", 2e5, 1e5)
