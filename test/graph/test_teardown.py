"""teardown.bounded: a process stuck in C code that holds the GIL (as Fast DDS's livelocked
participant deletion does) still ends, with the node's exit code and its stacks in the log."""
import subprocess
import sys

STUCK = r"""
import re, sys
from nash_cl_ros.graph.teardown import bounded
with bounded(int(sys.argv[1]), timeout=1.0):
    re.match(r"(a+)+$", "a" * 64 + "b")  # exponential backtracking inside C, GIL held throughout
print("not reached")
"""

DISARMED = r"""
import time
from nash_cl_ros.graph.teardown import bounded
with bounded(5, timeout=0.5):
    pass
time.sleep(1.5)  # past the timeout: a timer left armed would end the process with 5 here
print("exited normally")
"""


def _run(source, *args):
    return subprocess.run([sys.executable, "-c", source, *args], capture_output=True, text=True, timeout=120)


def test_stuck_teardown_exits_with_the_given_code_and_dumps_stacks():
    for code in (0, 7):
        result = _run(STUCK, str(code))
        assert result.returncode == code, result.stderr
        assert "not reached" not in result.stdout
        assert "Timeout" in result.stderr and "match" in result.stderr, result.stderr


def test_a_teardown_that_ends_disarms_the_timer():
    result = _run(DISARMED)
    assert result.returncode == 0, result.stderr
    assert "exited normally" in result.stdout and "Timeout" not in result.stderr
