"""Fixtures of the recording tests: one recording of a short lockstep run published in-process
(nash_cl_ros.synthetic_run) and written by the real ``recorder`` executable."""
import pytest

from recording_helpers import CHUNK_SIZE, STEPS, run_synthetic, short_params_file

_CACHE = {}


@pytest.fixture
def recorded_run(ros_context, tmp_path_factory):
    """(bag directory, published [(topic, bytes)], params file) of one recording, made once."""
    if "run" not in _CACHE:
        base = tmp_path_factory.mktemp("recorded")
        params = short_params_file(base, duration=STEPS * 0.001)
        out = base / "run"
        published, _ = run_synthetic(ros_context, out, STEPS, params, chunk_size=CHUNK_SIZE, **{"run.duration": STEPS * 0.001})
        _CACHE["run"] = (out, published, params)
    return _CACHE["run"]
