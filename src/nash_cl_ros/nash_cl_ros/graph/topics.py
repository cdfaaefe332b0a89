"""The graph's topic contract: names (relative to the node namespace), types and QoS.

Any plant, robot or tool that honours this contract can take part in a game.
Names are relative, so ``--ros-args -r __ns:=/my_game`` moves a whole graph.
"""
from __future__ import annotations

import os

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, Control, GameStatus, LearningDiagnostics, State
from rosgraph_msgs.msg import Clock

# Lockstep traffic: reliable, and transient-local so that start-up order does not matter
# (a node that joins late still gets the last samples). The depth gives a recorder that
# falls behind for a moment room to catch up without the writer dropping samples.
LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Realtime traffic on the hot topics (state, control, actor_weights, bundle) means the latest
# value: each writer keeps only its newest sample, so a reader that was cut off or joins late
# is handed the newest one and never a backlog (a gap in the steps is a lost message).
# Reliable rather than best effort: `bench graph --only qos` (2 players, runs interleaved)
# measured best effort 2-7 % cheaper in CPU per tick and neither under 1 % late above
# 500 Hz (README, "Realtime QoS"); reliable keeps every reader that asks for reliable
# (the recorder, replay, rosbag2 tools, the lockstep profile) matched. Transient local for
# the same reason and so that a late joiner gets the newest sample at once.
# NASH_CL_REALTIME_RELIABILITY=best_effort is the other way, for measuring it (every reader,
# this module's included, is then best effort too).
_REALTIME_RELIABILITY = (ReliabilityPolicy.BEST_EFFORT if os.environ.get("NASH_CL_REALTIME_RELIABILITY") == "best_effort"
                         else ReliabilityPolicy.RELIABLE)
REALTIME_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=_REALTIME_RELIABILITY,
    durability=DurabilityPolicy.TRANSIENT_LOCAL if _REALTIME_RELIABILITY == ReliabilityPolicy.RELIABLE
    else DurabilityPolicy.VOLATILE,
)
# Monitoring traffic (diagnostics, status): reliable. The graph's own readers are volatile,
# they want what comes after they join ...
MONITOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# ... and the writers keep their history (transient local), so that a recorder is handed what
# was sent before it was matched: a player's first diagnostics can go out before its
# participant has discovered the recorder's reader (the plant waits for the recorder's state
# reader only), and a volatile writer loses them. A volatile reader gets no history from it.
MONITOR_WRITER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# The coordinator's latched last learning state of one player, for a restarted player: one
# topic per player and depth 1, so a late joiner is handed exactly the newest (a shared
# topic's history would arrive oldest first, and a player could join on an old one).
CHECKPOINT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

STATE = "state"  # plant -> players: x_k
CONTROL = "control"  # players -> plant: u_i(x_k)
ACTOR_WEIGHTS = "actor_weights"  # players -> coordinator: W_ai after k updates
BUNDLE = "actor_weights_bundle"  # coordinator -> players: all W_aj of step k
DIAGNOSTICS = "diagnostics"  # players -> anyone: learning state and Bellman errors
STATUS = "status"  # coordinator -> anyone: run state, missing and stale players
CHECKPOINTS = "checkpoints"  # coordinator -> restarted players: checkpoints/player_<i>, see checkpoint_topic
CLOCK = "/clock"  # plant: simulated time
STATE_SOURCES = ("plant", "robot_bridge")  # the nodes that may publish `state` (README: one source per stream)

# name -> (type, QoS): what the recorder subscribes to and what replay republishes.
GRAPH_TOPICS = {
    STATE: (State, LOCKSTEP_QOS),
    CONTROL: (Control, LOCKSTEP_QOS),
    ACTOR_WEIGHTS: (ActorWeights, LOCKSTEP_QOS),
    BUNDLE: (ActorWeightsBundle, LOCKSTEP_QOS),
    DIAGNOSTICS: (LearningDiagnostics, MONITOR_WRITER_QOS),
    STATUS: (GameStatus, MONITOR_WRITER_QOS),
    CLOCK: (Clock, CLOCK_QOS),
}


def hot_qos(realtime: bool) -> QoSProfile:
    """The writers' QoS of state, control, actor_weights and the bundle in this mode."""
    return REALTIME_QOS if realtime else LOCKSTEP_QOS


def realtime_reader_qos(writers: int = 1) -> QoSProfile:
    """A realtime reader's QoS of a hot topic with ``writers`` regular publishers. The
    writers' depth of 1 is what keeps a backlog off the link; the reader's depth bounds only
    what has arrived and this node has not taken yet (a burst, a moment of CPU starvation),
    all of it newer than what it took before. DDS keeps the depth per instance, and a topic
    without keys is one instance for all its writers, so it grows with them: a depth of 1
    would let one player's sample push out another's, or a foreign burst a real sample,
    before the node takes them."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10 * max(1, writers), reliability=_REALTIME_RELIABILITY,
                      durability=REALTIME_QOS.durability)  # a late joiner is handed each writer's newest sample


def coordinator_takes_state(realtime: bool, num_players: int) -> bool:
    """Whether the coordinator subscribes to ``state``: only in a one-player lockstep game
    (staleness against the plant). In lockstep with two or more players the players' own
    steps say who holds the game up; in realtime the players' weights say when the learning
    began (the run's duration is timed from it) and how far it is. A state the coordinator
    does not take is one delivery a step fewer (about 10 % of a 2-player lockstep step here,
    and in realtime one process fewer woken at every sample)."""
    return not realtime and num_players == 1


def checkpoint_topic(player: int) -> str:
    """The latched last learning state of player ``player`` (numbered 1..N)."""
    return f"{CHECKPOINTS}/player_{player}"
