"""The graph's Fast DDS settings (fastdds_profiles.xml beside this file): faster discovery
of a node that joins late and faster acknowledgement of the last samples, which together
took about 3.4 s of every run's start and end. Pure environment, no rclpy import."""
from __future__ import annotations

import os
from pathlib import Path

PROFILES = Path(__file__).with_name("fastdds_profiles.xml")
_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_graph_profiles(environ=os.environ) -> bool:
    """Point Fast DDS at the graph's profiles unless the user chose profiles of their own
    (either variable set, even empty). Call before rclpy.init; children inherit it."""
    if any(name in environ for name in _VARIABLES) or not PROFILES.is_file():
        return False
    environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILES)
    return True
