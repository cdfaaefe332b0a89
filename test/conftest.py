"""Fixtures for tests that run a real ROS 2 graph, and the ``graph`` marker they imply.

rclpy is imported inside the fixtures only, so the pure-numpy tests (test/core/) run
without ROS. Each test that uses ``ros_domain`` gets its own ROS_DOMAIN_ID and keeps
discovery on this host; ``ros_context`` adds its own rclpy context on that domain. Every test that
starts DDS (nodes as processes, or an rclpy context here) takes one of the two, so a test using
either is marked ``graph`` here (``scripts/test.sh --quick`` runs ``-m "not graph"``); a test that
chooses per case (test_docs_commands.py) marks its cases itself.
"""
import itertools
import os
import zlib

import pytest

_RECORDING_CACHE = {}
GRAPH_FIXTURES = {"ros_domain", "ros_context"}


def pytest_collection_modifyitems(items):
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)
    # The files with a slow test first (a stable sort keeps each file's own order): on several
    # workers (pytest-xdist --dist loadfile) the long files start at once and the short ones
    # fill in around them, instead of one long file running alone at the end.
    slow_files = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow_files)


@pytest.fixture(autouse=True)
def _probe_executor(request, monkeypatch):
    """Realtime tests' probes on the SingleThreadedExecutor (support.graph_nodes.PROBE_EXECUTOR)."""
    if request.node.get_closest_marker("realtime"):
        from support import graph_nodes

        monkeypatch.setattr(graph_nodes, "PROBE_EXECUTOR", "single")


_counter = itertools.count()
_PID_OFFSET = zlib.crc32(str(os.getpid()).encode())  # concurrent pytest runs start apart
# pytest-xdist workers (gw0, gw1, ...) of one run take disjoint domains: worker k of n the
# domains 1 + k, 1 + k + n, ... up to DOMAINS, so that two of its graph tests never share one.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
DOMAINS = 200  # Fast DDS takes ROS_DOMAIN_ID up to 232


def _next_domain() -> int:
    if _WORKER.startswith("gw"):
        index, workers = int(_WORKER[2:]), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
        return 1 + index + workers * (next(_counter) % (DOMAINS // workers))
    return 1 + (_PID_OFFSET + next(_counter)) % 100


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID distinct for each test of this run (1..100, or on pytest-xdist workers
    1..DOMAINS shared out among them); also set in os.environ (with
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) for nodes started as subprocesses."""
    domain_id = _next_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain_id


@pytest.fixture
def ros_context(ros_domain):
    """An initialised rclpy Context of its own on the test's domain; shut down afterwards.
    (On Jazzy `with rclpy.init()` does not work, hence init/try_shutdown.)"""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def recorded_run(ros_context, tmp_path_factory):
    """(bag directory, published [(topic, bytes)], params file) of one recording of a short
    lockstep run published in-process (nash_cl_ros.bench.synthetic_run) and written by the real
    ``recorder`` executable; made once per test run (the recording and CLI tests share it)."""
    from support.recording_helpers import CHUNK_SIZE, STEPS, run_synthetic, short_params_file

    if "run" not in _RECORDING_CACHE:
        base = tmp_path_factory.mktemp("recorded")
        params = short_params_file(base, duration=STEPS * 0.001)
        out = base / "run"
        published, _ = run_synthetic(ros_context, out, STEPS, params, chunk_size=CHUNK_SIZE, **{"run.duration": STEPS * 0.001})
        _RECORDING_CACHE["run"] = (out, published, params)
    return _RECORDING_CACHE["run"]


IDENTIFIER_STEPS = 400  # 8 integral pairs of 50 steps: theta_hat identified (q = 6); < the QoS depth


@pytest.fixture
def recorded_identifier_run(ros_context, tmp_path_factory):
    """Like ``recorded_run``, of config/two_player_unknown_drift.yaml for IDENTIFIER_STEPS steps."""
    from support.recording_helpers import CHUNK_SIZE, run_synthetic, short_params_file

    if "identifier" not in _RECORDING_CACHE:
        base = tmp_path_factory.mktemp("recorded_identifier")
        duration = IDENTIFIER_STEPS * 0.001
        params = short_params_file(base, duration=duration, source="two_player_unknown_drift.yaml")
        out = base / "run"
        published, _ = run_synthetic(ros_context, out, IDENTIFIER_STEPS, params, chunk_size=CHUNK_SIZE, **{"run.duration": duration})
        _RECORDING_CACHE["identifier"] = (out, published, params)
    return _RECORDING_CACHE["identifier"]
