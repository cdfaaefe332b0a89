"""The benchmarks find what they measure: their params files, and one-round runs of the step
table and the identifier's comparison (the numbers themselves are for bench core to print, not
to assert)."""
import math

from nash_cl_ros.bench import core, core_floor


def test_bench_core_finds_its_params_files():
    assert core.DEFAULT_CONFIG.is_file(), core.DEFAULT_CONFIG
    assert core.ARM_CONFIG.is_file(), core.ARM_CONFIG


def test_the_step_table_prints_simulate_against_its_floor(capsys):
    config = core.load_params_file(core.DEFAULT_CONFIG)
    assert core._step_table([("default game", config, 0.0)], 50, 1)
    out = capsys.readouterr().out
    assert "default game" in out and "(target <= 2x)" in out


def test_the_arm_without_its_identifier_knows_f():
    config = core._without_identifier(core.ARM_CONFIG)
    assert not any(s.identifier.enabled for s in config.players)
    assert all(s.identifier.enabled for s in core.load_params_file(core.ARM_CONFIG).players)


def test_the_identifier_comparison_replays_a_run_and_times_its_floor():
    sample, floor = core._identifier_cost(core.load_params_file(core.ARM_CONFIG), 100, 1)
    assert math.isfinite(sample) and sample > 0 and math.isfinite(floor) and floor > 0


def test_the_floor_steps_the_game_it_is_given():
    assert core_floor.laws_floor(core.load_params_file(core.DEFAULT_CONFIG), 20) > 0
