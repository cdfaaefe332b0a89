"""launch.progress: the two renderings of the run's progress (a terminal's line rewritten in
place, a pipe's line every 0.5 s) show the same view of the monitor's latest messages, in the
formats users and the multi-host test read."""
import types

import numpy as np
from nash_cl_msgs.msg import GameStatus, LearningDiagnostics, State

from nash_cl_ros.launch.progress import compact_progress, progress_line, progress_view

IDEAL = [np.array([0.5, 0.0, 1.0]), None]  # W* of player 1 known, of player 2 not


def _monitor(first_state_wall=None):
    """What the launcher's Monitor holds, as real messages: a status, the newest state, diagnostics."""
    return types.SimpleNamespace(
        status=GameStatus(state="running", time=1.0, missing_players=[], stale_players=[2]),
        state=State(time=1.25, step=1250),
        diagnostics=[LearningDiagnostics(player=1, bellman_error=-1.5e-3, critic_weights=[0.5, 0.1, 1.2],
                                         late_steps=3, lost_messages=1),
                     LearningDiagnostics(player=2, bellman_error=2e-4, critic_weights=[0.2, 0.0, 0.5])],
        first_state=None if first_state_wall is None else (0, 0.0), first_state_wall=first_state_wall)


def test_the_view_takes_the_states_time_and_each_players_worst_weight_error():
    view = progress_view(_monitor(), IDEAL)
    assert view.t == 1.25 and view.status == ["running", "stale [2]"]
    assert [p.player for p in view.players] == [1, 2]
    assert np.isclose(view.players[0].weight_error, 0.2) and view.players[1].weight_error is None


def test_the_piped_line_has_every_players_numbers():
    assert progress_line(_monitor(), IDEAL, 10.0) == (
        "t =   1.250 / 10 s  running  stale [2]  P1: delta -1.50e-03 |Wc-W*| 2.00e-01 late 3 lost 1  "
        "P2: delta  2.00e-04")


def test_the_terminal_line_has_the_worst_player_and_the_late_steps():
    assert compact_progress(_monitor(), IDEAL, 10.0) == (
        "t =   1.250 / 10 s  worst delta 1.50e-03  worst |Wc-W*| 2.00e-01  running  stale [2]  late steps 3")


def test_without_messages_both_lines_say_only_the_time():
    empty = types.SimpleNamespace(status=None, state=None, diagnostics=[None, None], first_state=None)
    assert progress_line(empty, IDEAL, 10.0) == "t =   0.000 / 10 s"
    assert compact_progress(empty, IDEAL, 10.0) == "t =   0.000 / 10 s"
