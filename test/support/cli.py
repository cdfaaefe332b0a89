"""``python -m nash_cl_ros ARGS`` run in the test's own interpreter: the same ``main(argv)`` the
module's ``__main__`` calls, its exit code and what it printed, without a new process's seconds of
imports. Commands that start rclpy (``replay``, ``bench``) stay processes, and so do the tests
whose subject is the process (its exit code as the shell sees it, a signal)."""
from __future__ import annotations

import contextlib
import io
import subprocess
import sys

AS_PROCESS = ("replay", "bench")


def run_cli(*args, cwd=None) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``python -m nash_cl_ros ARGS``."""
    argv = [str(a) for a in args]
    if argv[:1] and argv[0] in AS_PROCESS:
        proc = subprocess.run([sys.executable, "-m", "nash_cl_ros", *argv], capture_output=True, text=True,
                              cwd=cwd, timeout=300)
        return proc.returncode, proc.stdout, proc.stderr
    from nash_cl_ros.__main__ import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: --help (0) or a bad argument (2, its message on stderr)
            code = exc.code if isinstance(exc.code, int) or exc.code is None else 1
            if isinstance(exc.code, str):
                print(exc.code, file=sys.stderr)
    return int(code or 0), out.getvalue(), err.getvalue()
