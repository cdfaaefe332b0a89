"""bench sweep finds the default game and its measurements run (the numbers are for the
benchmark to print, not to assert)."""
import math

from nash_cl_ros.bench import sweep


def test_bench_sweep_finds_its_params_file_and_measures():
    assert sweep.DEFAULT_CONFIG.is_file(), sweep.DEFAULT_CONFIG
    wall, cpu = sweep._serial(0.02, 1)
    assert 0 < wall < 1 and 0 < cpu < 1
    per_run_step = sweep._batched(10, 0.02, 1)
    assert 0 < per_run_step < 1
    per_run, config = sweep._memory((5, 10), 5)
    assert per_run > 0 and config > 0
    # 2 x (N M (p C + D + p^2 + 3p + p N p) + N p N p + slot 0) for N = 2, M = 25, p = 3
    assert sweep._flops_per_run_step() == 2 * (2 * 25 * (3 * 7 + 19 + 9 + 9 + 18) + 36 + 2 * (9 + 9) + 4 * 4 * 3)
    assert math.isfinite(sweep._peak_flops(64, 1))
