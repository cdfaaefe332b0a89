"""A node process ends even when the middleware's teardown hangs.

Fast DDS 2.14 (Jazzy) can livelock while it deletes a participant whose peers are leaving at
the same moment, as every node of a finished game does: ``DomainParticipant::set_listener``
spins for a discovery callback that never completes (see eProsima/Fast-DDS#6513). The call
holds the GIL, so no Python thread, timer or signal handler runs again. Two things need no
GIL and are armed around the teardown (``shut_down``):

- faulthandler's watchdog writes every thread's stack into the node's log after
  ``timeout`` seconds, which says where it hung;
- a POSIX timer (``timer_create`` with ``SIGEV_THREAD``) runs libc ``_exit(code)`` on a
  thread of its own half a second later, so the process still ends with the exit code the
  node finished with. The graph's nodes have had their publications acknowledged by then
  (``lifecycle.Finisher``), so what hangs is only the goodbye.

Where the timer cannot be made (not Linux/glibc), faulthandler ends the process instead,
with exit code 1.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import sys

_SIGEV_THREAD = 2  # <bits/sigevent-consts.h>
_CLOCK_MONOTONIC = 1
TEARDOWN_TIMEOUT_S = 10.0


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


class _Sigevent(ctypes.Structure):
    # glibc's struct sigevent, 64 bytes: union sigval, signo, notify, then the
    # SIGEV_THREAD pair (function, attributes) inside a padded union.
    _fields_ = [
        ("sigev_value", ctypes.c_void_p),
        ("sigev_signo", ctypes.c_int),
        ("sigev_notify", ctypes.c_int),
        ("sigev_notify_function", ctypes.c_void_p),
        ("sigev_notify_attributes", ctypes.c_void_p),
        ("_pad", ctypes.c_byte * 32),
    ]


class _ExitTimer:
    """A POSIX timer that calls libc ``_exit(code)`` from a thread of its own."""

    def __init__(self, seconds: float, code: int):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        try:
            self._create, self._settime, self._delete = libc.timer_create, libc.timer_settime, libc.timer_delete
        except AttributeError:  # glibc < 2.34 keeps them in librt
            librt = ctypes.CDLL(ctypes.util.find_library("rt") or "librt.so.1", use_errno=True)
            self._create, self._settime, self._delete = librt.timer_create, librt.timer_settime, librt.timer_delete
        self._event = _Sigevent(sigev_value=code & 0xFF, sigev_notify=_SIGEV_THREAD,
                                sigev_notify_function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
        self._timer = ctypes.c_void_p()
        if self._create(_CLOCK_MONOTONIC, ctypes.byref(self._event), ctypes.byref(self._timer)) != 0:
            raise OSError(ctypes.get_errno(), "timer_create failed")
        whole = int(seconds)
        when = _Itimerspec(it_value=_Timespec(whole, int((seconds - whole) * 1e9)))
        if self._settime(self._timer, 0, ctypes.byref(when), None) != 0:
            self.cancel()
            raise OSError(ctypes.get_errno(), "timer_settime failed")

    def cancel(self) -> None:
        if self._timer is not None:
            self._delete(self._timer)
            self._timer = None


def _exit_timer(seconds: float, code: int):
    if not sys.platform.startswith("linux") or ctypes.sizeof(_Sigevent) != 64:
        return None
    try:
        return _ExitTimer(seconds, code)
    except (OSError, AttributeError):
        return None


@contextlib.contextmanager
def bounded(code: int, timeout: float = TEARDOWN_TIMEOUT_S):
    """What runs inside may take ``timeout`` seconds; then the stacks go to stderr and the
    process exits with ``code``. Disarmed when the block ends."""
    timer = _exit_timer(timeout + 0.5, code)
    faulthandler.dump_traceback_later(timeout, exit=timer is None)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        if timer is not None:
            timer.cancel()


def shut_down(nodes, code: int, timeout: float = TEARDOWN_TIMEOUT_S) -> None:
    """Destroy ``nodes`` (one node, a list of them, or None) and shut rclpy down, within
    ``timeout`` seconds for all of it (see above)."""
    import os
    import time

    import rclpy

    started = time.time()
    with bounded(code, timeout):
        for node in (nodes if isinstance(nodes, (list, tuple)) else [nodes]):
            if node is not None:
                node.destroy_node()
        destroyed = time.time()
        rclpy.try_shutdown()
    if os.environ.get("NASH_CL_TIMELINE"):  # development aid: where a node's exit goes
        print(f"teardown: started {started:.3f}, node destroyed +{destroyed - started:.3f} s, "
              f"rclpy shut down +{time.time() - started:.3f} s", file=sys.stderr, flush=True)
