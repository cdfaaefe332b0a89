"""bench realtime: its CPU per tick from /proc samples, and one real row of its table (the plant
graph in one process, over DDS) with every figure present and consistent (the figures
themselves are for the benchmark to print, not to assert)."""
import pytest

from nash_cl_ros.bench import realtime


def test_cpu_per_tick_is_the_slope_over_the_middle_of_the_run():
    # 1 ms of CPU per 0.1 s at 100 ticks/s: 100 us a tick; the start-up burst and the
    # teardown are outside the window (0.2 s before the first process's last sample, back 0.6 x 5 s).
    samples = [(t / 10, 0.5 + 0.001 * t) for t in range(0, 61)]
    samples[0] = (0.0, 0.0)  # start-up
    other = [(t / 10, 2 * 0.001 * t) for t in range(0, 61)]
    result = realtime.cpu_per_tick({"host": samples, "robot": other, "recorder": other}, 5.0, 100.0)
    assert set(result) == {"host", "robot"}  # the recorder is not the graph's
    assert result["host"] == pytest.approx(100.0) and result["robot"] == pytest.approx(200.0)


@pytest.mark.realtime
def test_a_realtime_row_of_the_plant_graph_in_one_process(ros_domain):
    row = realtime.realtime_row("plant", 200, True, 1.0, 0)
    assert row["processes"] == "one" and "late" in row, row
    assert 0 <= row["late"] <= 1 and row["samples"] > 0 and row["lost"] >= 0 and row["lag"] >= 0
    # the share of the 200 Hz asked that the plant took (None: the launcher timed too few states)
    assert row["kept"] is None or 0 < row["kept"] < 2
    assert set(row["cpu"]) == {"host"} and row["cpu_total"] > 0
