"""A child for the supervisor's tests: ignores the signals named on its command line (SIGINT,
SIGTERM), dumps its Python stacks on SIGUSR1 (faulthandler, as every node does), says "ready"
and waits to be stopped; with ``--spin`` it burns CPU meanwhile.

    python test/graph/stubborn_process.py [--spin] [SIGNAL ...]
"""
import faulthandler
import signal
import sys


def main(words: list[str]) -> None:
    for name in (word for word in words if word != "--spin"):
        signal.signal(getattr(signal, name), signal.SIG_IGN)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    print("ready", flush=True)
    if "--spin" in words:
        while True:
            pass
    while True:
        signal.pause()


if __name__ == "__main__":
    main(sys.argv[1:])
