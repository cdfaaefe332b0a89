"""Hosts for the multi-host tests: Linux network namespaces joined by a bridge.

One namespace per "host", each with one veth end (an address in a private /24, lo up,
multicast routed to it), and one more holding the bridge with the peer ends (multicast
snooping off, so DDS's discovery multicast reaches every port). The veth pairs are made from
inside the host namespaces with their peer end put straight into the bridge's, so nothing
is added to the root namespace, and deleting the namespaces deletes every veth and the
bridge with them. Traffic between hosts is real UDP (Fast DDS does not use shared memory
across namespaces). Needs root and ``ip``; ``Hosts.unavailable()`` says why not.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20, check=check)


class Hosts:
    def __init__(self, names, subnet: int | None = None):
        tag = f"ncl{os.getpid() % 100000}"
        self.subnet = 200 + os.getpid() % 50 if subnet is None else subnet
        self.bridge_ns = f"{tag}_br"
        self.namespaces = {name: f"{tag}_{name}" for name in names}
        self.addresses = {name: f"10.231.{self.subnet}.{i + 1}" for i, name in enumerate(names)}
        self.processes: list[subprocess.Popen] = []
        self._logs = []
        try:
            self._create()
        except BaseException:
            self.close()
            raise

    @staticmethod
    def unavailable() -> str | None:
        """Why namespaces cannot be made here (None: they can)."""
        if shutil.which("ip") is None:
            return "no `ip` command (iproute2)"
        if os.geteuid() != 0:
            return "not root: network namespaces need CAP_SYS_ADMIN"
        probe = f"ncl_probe_{os.getpid()}"
        made = _ip("netns", "add", probe, check=False)
        if made.returncode != 0:
            return f"`ip netns add` failed: {made.stderr.strip()}"
        _ip("netns", "del", probe, check=False)
        return None

    def _create(self):
        _ip("netns", "add", self.bridge_ns)
        _ip("-n", self.bridge_ns, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
        _ip("-n", self.bridge_ns, "link", "set", "br0", "up")
        for i, (name, ns) in enumerate(self.namespaces.items()):
            _ip("netns", "add", ns)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"port{i}", "netns", self.bridge_ns)
            _ip("-n", self.bridge_ns, "link", "set", f"port{i}", "master", "br0")
            _ip("-n", self.bridge_ns, "link", "set", f"port{i}", "up")
            _ip("-n", ns, "addr", "add", f"{self.addresses[name]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up", "multicast", "on")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")

    def start(self, host: str, command: list, log_path: Path, env=None) -> subprocess.Popen:
        """``command`` on ``host``, output to ``log_path``; stopped by close() at the latest."""
        log = open(log_path, "wb")
        self._logs.append(log)
        process = subprocess.Popen(["ip", "netns", "exec", self.namespaces[host], *command], stdout=log,
                                   stderr=subprocess.STDOUT, env=env, start_new_session=True)
        process.log_path = log_path
        self.processes.append(process)
        return process

    def cut(self, host: str) -> None:
        _ip("-n", self.namespaces[host], "link", "set", "eth0", "down")

    def heal(self, host: str) -> None:
        _ip("-n", self.namespaces[host], "link", "set", "eth0", "up")

    def close(self) -> None:
        for process in self.processes:
            if process.poll() is None:
                try:
                    os.killpg(process.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for process in self.processes:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                pass
        for log in self._logs:
            log.close()
        for ns in [*self.namespaces.values(), self.bridge_ns]:
            _ip("netns", "del", ns, check=False)


def wait_exit(process: subprocess.Popen, timeout: float) -> tuple[int, float]:
    """(exit code, time.time() when the exit was seen, to 20 ms); AssertionError with the log
    after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while process.poll() is None:
        if time.monotonic() > deadline:
            raise AssertionError(f"{process.args[4:]} did not exit within {timeout} s; log:\n"
                                 + Path(process.log_path).read_text(errors="replace")[-4000:])
        time.sleep(0.02)
    return process.returncode, time.time()
