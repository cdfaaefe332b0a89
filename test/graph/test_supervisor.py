"""graph.supervisor: a child is stopped by the first signal it does not ignore (SIGINT, then
SIGTERM, then SIGKILL, each after a bounded wait), its stacks land in its log on request, its
CPU seconds agree with the kernel's own count, and node executables are found."""
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from nash_cl_ros.graph import supervisor
from nash_cl_ros.graph.supervisor import ChildProcess

STUBBORN = str(Path(__file__).with_name("stubborn_process.py"))
DEADLINE = 60.0


def _start(tmp_path, *words, log=True):
    """A stubborn child, once it has said it is ready (its handlers are in place by then)."""
    if not log:
        child = ChildProcess("stubborn", [sys.executable, STUBBORN, *words], pipe=True)
        assert child.process.stdout.readline().strip() == "ready"
        return child
    child = ChildProcess("stubborn", [sys.executable, STUBBORN, *words], tmp_path / "stubborn.log")
    end = time.monotonic() + DEADLINE
    while "ready" not in child.output():
        assert child.poll() is None and time.monotonic() < end, child.output()
        time.sleep(0.02)  # polling the log it writes, not waiting for a time to pass
    return child


@pytest.mark.parametrize("ignored, expected", [
    ((), -signal.SIGINT),
    (("SIGINT",), -signal.SIGTERM),
    (("SIGINT", "SIGTERM"), -signal.SIGKILL),
])
def test_stop_goes_on_to_the_next_signal_after_a_bounded_wait(tmp_path, ignored, expected):
    child = _start(tmp_path, *ignored, log=False)
    started = time.monotonic()
    assert child.stop(timeout=0.3) == expected
    # one bounded wait per ignored signal, and no more (a generous margin for a loaded machine)
    assert time.monotonic() - started < 0.3 * len(ignored) + 10.0
    assert child.poll() == expected and child.stop() == expected  # a second stop only reports


def test_stop_may_begin_later_in_the_sequence(tmp_path):
    child = _start(tmp_path, log=False)
    assert child.stop(first=signal.SIGKILL) == -signal.SIGKILL


def test_own_session_signals_the_whole_group(tmp_path):
    child = ChildProcess("stubborn", [sys.executable, STUBBORN], pipe=True, own_session=True)
    assert child.process.stdout.readline().strip() == "ready"
    assert os.getpgid(child.pid) == child.pid != os.getpgid(0)
    assert child.stop(timeout=5.0) == -signal.SIGINT


def test_dump_stacks_writes_the_childs_python_stacks_into_its_log(tmp_path):
    child = _start(tmp_path, "SIGINT")
    child.dump_stacks()
    end = time.monotonic() + DEADLINE
    while "stubborn_process.py" not in child.output():
        assert time.monotonic() < end, child.output()
        time.sleep(0.02)  # polling the log, as above
    assert child.poll() is None  # a stack dump does not stop it
    child.stop(timeout=5.0)
    log = child.output()
    assert "Current thread" in log or "Thread 0x" in log, log
    assert 'in main' in log, log
    assert child.tail(lines=1).startswith("  stubborn| ")


def test_wait_says_none_while_running_and_the_code_once_exited(tmp_path):
    child = _start(tmp_path, log=False)
    assert child.wait(0.05) is None
    child.send(signal.SIGTERM)
    assert child.wait(DEADLINE) == -signal.SIGTERM
    child.close()


def test_cpu_seconds_agree_with_the_kernels_count_of_this_process():
    end = time.process_time() + 0.2
    while time.process_time() < end:  # burn some CPU of our own
        pass
    # the same utime + stime, read two ways: /proc (clock ticks of 10 ms) and getrusage
    assert abs(supervisor.cpu_seconds(os.getpid()) - time.process_time()) < 0.05


def test_cpu_seconds_of_a_busy_child_grow_and_end_with_it(tmp_path):
    child = _start(tmp_path, "--spin", log=False)
    end = time.monotonic() + DEADLINE
    while (child.cpu_seconds() or 0.0) < 0.1:
        assert time.monotonic() < end, "the spinning child used no CPU"
        time.sleep(0.02)
    child.stop(timeout=5.0)
    assert child.cpu_seconds() is None and supervisor.cpu_seconds(child.pid) is None


def test_process_start_time_is_this_processs():
    psutil = pytest.importorskip("psutil")  # the reference: psutil's own reading of the start time
    # psutil counts from the boot time of /proc/stat (whole seconds), this from now - uptime:
    # they agree to about a second; a wrong field of /proc/self/stat would be far off
    assert abs(supervisor.process_start_time() - psutil.Process().create_time()) < 1.5
    assert supervisor.process_start_time() <= time.time()


def test_the_node_executables_are_found():
    path = supervisor.installed_executable("plant")
    assert os.access(path, os.X_OK) and Path(path).parent.name == "nash_cl_ros"
    command = supervisor.executable("plant")
    assert command == (["ros2", "run", "nash_cl_ros", "plant"] if supervisor.shutil.which("ros2") else [path])
