"""Node processes, supervised: the one place that starts, watches and stops them.

``executable(name)`` finds a node executable; ``ChildProcess`` starts it with its arguments and
environment, its output to a log file (or a pipe, or this process's own streams), and stops it
with bounded waits: SIGINT, then SIGTERM, then SIGKILL. ``dump_stacks`` asks a node that does
not exit for its Python stacks (SIGUSR1; graph.process.run_node registers faulthandler for it).
``cpu_seconds`` and ``process_start_time`` read /proc. The launcher, ``bench graph`` and the
graph tests all start their nodes through here.

Standard library only (the executable lookup uses ament_index_python, which rclpy brings).
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

STOP_TIMEOUT_S = 5.0  # after each stop signal, before the next (SIGINT, SIGTERM, SIGKILL)
STACK_DUMP_WAIT_S = 0.2  # for faulthandler to write the stacks before the node is stopped
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)


def installed_executable(name: str) -> str:
    """The installed file of node executable ``name`` (what ``ros2 run nash_cl_ros name`` starts)."""
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix("nash_cl_ros"), "lib", "nash_cl_ros", name)


def executable(name: str) -> list[str]:
    """How to start node executable ``name``: ``ros2 run`` if there is a ROS 2 CLI, else the
    same installed file that ``ros2 run`` would start."""
    if shutil.which("ros2"):
        return ["ros2", "run", "nash_cl_ros", name]
    return [installed_executable(name)]


def _proc_stat(pid) -> list[str]:
    """The fields of /proc/PID/stat after the command name (which may hold spaces): field 3 on."""
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a live process (/proc/PID/stat), None once it is gone."""
    try:
        fields = _proc_stat(pid)
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def process_start_time() -> float:
    """Wall time (time.time()) at which this process was started: the user's command.

    ``scripts/run_game.sh`` execs this interpreter, and the venv's bootstrapper re-executes it
    once, both in the same process, so its start time (/proc/self/stat) is the command's."""
    try:
        start_ticks = int(_proc_stat("self")[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return time.time() - (uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return time.time()


class ChildProcess:
    """One node (or helper program) as a child process.

    ``log_path``: its stdout and stderr go to this file; ``pipe=True``: to a pipe
    (``process.stdout``, text); neither: to this process's own streams. ``own_session``: in a
    session of its own, so that a Ctrl-C in the terminal reaches this process only, which
    then stops its children in its own order; the stop signals then go to the whole group.
    """

    def __init__(self, name: str, command: list[str], log_path: Path | None = None, env: dict | None = None,
                 own_session: bool = False, pipe: bool = False):
        self.name = name
        self.command = list(command)
        self.log_path = None if log_path is None else Path(log_path)
        self._log = None if log_path is None else open(self.log_path, "wb")
        self.own_session = own_session
        if self._log is not None:
            streams = {"stdout": self._log, "stderr": subprocess.STDOUT}
        elif pipe:
            streams = {"stdout": subprocess.PIPE, "text": True}
        else:
            streams = {}
        self.process = subprocess.Popen(self.command, env=env, start_new_session=own_session, **streams)

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self) -> int | None:
        return self.process.poll()

    def wait(self, timeout: float | None = None) -> int | None:
        """The exit code, or None if it is still running after ``timeout`` seconds."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def cpu_seconds(self) -> float | None:
        return cpu_seconds(self.process.pid) if self.process.poll() is None else None

    def output(self) -> str:
        """What the process wrote to its log so far (complete once it has exited: a node's log
        lines may sit in its stream buffer until then); '' without a log."""
        if self.log_path is None:
            return ""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def tail(self, lines: int = 15) -> str:
        """The log's last ``lines`` lines, each prefixed with the name."""
        return "\n".join(f"  {self.name}| {line}" for line in self.output().splitlines()[-lines:])

    def dump_stacks(self) -> None:
        """Ask the node for its Python stacks (faulthandler on SIGUSR1, see graph.process)."""
        try:
            os.kill(self.process.pid, signal.SIGUSR1)
            time.sleep(STACK_DUMP_WAIT_S)  # faulthandler writes from a signal handler: no reply to wait on
        except ProcessLookupError:
            pass

    def send(self, sig: int) -> bool:
        """Send ``sig`` (to the group if in a session of its own); False if it has gone."""
        try:
            if self.own_session:
                os.killpg(self.process.pid, sig)
            else:
                self.process.send_signal(sig)
            return True
        except ProcessLookupError:
            return False

    def stop(self, timeout: float = STOP_TIMEOUT_S, first: int = signal.SIGINT) -> int:
        """Stop it: ``first`` (SIGINT), then the later of SIGTERM and SIGKILL, each after
        ``timeout`` seconds; its exit code. A process that has exited is only reaped."""
        signals = STOP_SIGNALS[STOP_SIGNALS.index(first):] if first in STOP_SIGNALS else (first, *STOP_SIGNALS[1:])
        for sig in signals:
            if self.process.poll() is not None or not self.send(sig):
                break
            if self.wait(timeout) is not None:
                break
        code = self.process.wait()
        self.close()
        return code

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
        if self.process.stdout is not None:
            self.process.stdout.close()
