"""The benchmarks find what they measure: their params files, and a one-round run of the
identifier comparison (the numbers themselves are for bench core to print, not to assert)."""
from nash_cl_ros.bench import core


def test_bench_core_finds_its_params_files():
    assert core.DEFAULT_CONFIG.is_file(), core.DEFAULT_CONFIG
    assert core.UNKNOWN_DRIFT_CONFIG.is_file(), core.UNKNOWN_DRIFT_CONFIG


def test_the_identifier_comparison_runs_and_prints_its_ratio(capsys):
    core._identifier_cost(core.load_params_file(core.DEFAULT_CONFIG), 200, 1)
    out = capsys.readouterr().out
    assert "step cost identifier / known:" in out and "(target <= 1.3x)" in out
