"""Make the pure package importable without the ROS overlay (plain `pytest test/core`)."""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "nash_cl_ros"
if str(PACKAGE) not in sys.path:
    sys.path.insert(0, str(PACKAGE))
