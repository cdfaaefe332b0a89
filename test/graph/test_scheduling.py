"""lifecycle.batch_scheduling: every thread of the process goes under SCHED_BATCH (lockstep
nodes), unless NASH_CL_SCHED=other; checked in a process of its own."""
import os
import subprocess
import sys

import pytest

CHECK = r"""
import os, threading
from nash_cl_ros.graph.lifecycle import batch_scheduling
ready, stop = threading.Event(), threading.Event()
worker = threading.Thread(target=lambda: (ready.set(), stop.wait()))
worker.start(); ready.wait()
changed = batch_scheduling()
late = threading.Thread(target=lambda: print("late", os.sched_getscheduler(0) == os.SCHED_BATCH))
late.start(); late.join()
def policy(tid):
    try:
        return os.sched_getscheduler(int(tid))
    except ProcessLookupError:  # a thread that ended between the listing and the look (seen once)
        return None
policies = {policy(tid) for tid in os.listdir("/proc/self/task")} - {None}
stop.set(); worker.join()
print("changed", changed)
print("all batch", policies == {os.SCHED_BATCH})
print("none batch", os.SCHED_BATCH not in policies)
"""


def _run(**env):
    result = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=60,
                            env={**os.environ, **env})
    assert result.returncode == 0, result.stderr
    return result.stdout


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="SCHED_BATCH is Linux-only")
def test_every_thread_and_later_ones_go_batch():
    out = _run(NASH_CL_SCHED="batch")
    assert "changed True" in out and "all batch True" in out and "late True" in out, out


@pytest.mark.skipif(not hasattr(os, "SCHED_BATCH"), reason="SCHED_BATCH is Linux-only")
def test_other_keeps_the_default_policy():
    out = _run(NASH_CL_SCHED="other")
    assert "changed False" in out and "none batch True" in out and "late False" in out, out
