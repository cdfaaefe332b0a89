"""``python -m nash_cl_ros.launch``: run a game as processes (scripts/run_game.sh)."""
import os
import sys

from .run_game import main

code = main()
# Every node has exited and the table is printed: skip the interpreter's finalisation.
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
