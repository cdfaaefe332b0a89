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


DISCOVERY_RANGES = {"local": "LOCALHOST", "subnet": "SUBNET"}
_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def use_discovery(hosts: str, environ=os.environ) -> str:
    """ROS 2's discovery range for ``--hosts`` (local: this machine only; subnet: the local
    network), unless ROS_AUTOMATIC_DISCOVERY_RANGE is set already, which wins. Call before
    rclpy.init. Returns the sentence every node puts in its start-up log line."""
    wanted = DISCOVERY_RANGES[hosts]
    given = environ.get(_RANGE)
    if given and given.upper() != wanted:
        where = f"discovery {given.upper()} ({_RANGE} wins over --hosts {hosts})"
    else:
        environ[_RANGE] = wanted
        where = f"discovery {wanted} (--hosts {hosts})"
    return where + discovery_context(environ)


def discovery_context(environ=os.environ) -> str:
    """", domain N[, static peers ...]": the rest of what decides who a node can see."""
    text = f", ROS_DOMAIN_ID {environ.get('ROS_DOMAIN_ID') or '0'}"
    if environ.get("ROS_STATIC_PEERS"):
        text += f", ROS_STATIC_PEERS {environ['ROS_STATIC_PEERS']}"
    return text


def discovery_now(environ=os.environ) -> str:
    """"discovery LOCALHOST, ROS_DOMAIN_ID 0": what this process uses now."""
    return f"discovery {(environ.get(_RANGE) or 'SUBNET (ROS default)').upper()}" + discovery_context(environ)


def discovery_hint(environ=os.environ) -> str:
    """What to try when peers do not appear, for the waiting messages."""
    if (environ.get(_RANGE) or "").upper() == "LOCALHOST":
        return "nodes on other machines are not seen with LOCALHOST discovery: start every node with --hosts subnet"
    return "check that every node uses the same ROS_DOMAIN_ID and namespace and that multicast reaches the other machines " \
           "(or list them in ROS_STATIC_PEERS)"
