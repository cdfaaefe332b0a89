"""The checks every graph node runs on a message before it uses it (graph.message_checks)."""
import math

import numpy as np

from nash_cl_ros.graph import message_checks as checks


def test_vectors_must_have_the_games_size_and_finite_values():
    assert checks.check_vector([1.0, 2.0], 2) is None
    assert checks.check_vector([1.0], 2) == checks.WRONG_SIZE
    assert checks.check_vector([1.0, math.nan], 2) == checks.NON_FINITE
    assert checks.check_vector(np.array([math.inf, 0.0]), 2) == checks.NON_FINITE
    assert checks.check_vector([-math.inf], 1) == checks.NON_FINITE


def test_a_state_has_n_values_and_all_or_none_of_the_applied_controls():
    assert checks.check_state([1.0, 1.0], [], 2, 2, 0.0) is None  # State 0
    assert checks.check_state([1.0, 1.0], [0.1, 0.2], 2, 2, 0.001) is None
    assert checks.check_state([1.0], [], 2, 2, 0.0) == checks.WRONG_SIZE
    assert checks.check_state([1.0, 1.0], [0.1], 2, 2, 0.0) == checks.WRONG_SIZE
    assert checks.check_state([math.nan, 1.0], [], 2, 2, 0.0) == checks.NON_FINITE
    assert checks.check_state([1.0, 1.0], [math.inf, 0.0], 2, 2, 0.0) == checks.NON_FINITE
    assert checks.check_state([1.0, 1.0], [], 2, 2, math.nan) == checks.NON_FINITE


def test_player_numbers_are_1_to_n():
    assert checks.check_player(1, 2) is None and checks.check_player(2, 2) is None
    assert checks.check_player(0, 2) == checks.BAD_PLAYER
    assert checks.check_player(7, 2) == checks.BAD_PLAYER


def test_lockstep_steps_are_the_one_waited_for_or_a_bounded_window_ahead():
    assert checks.check_lockstep_step(5, 5) is None
    assert checks.check_lockstep_step(5 + checks.LOCKSTEP_WINDOW, 5) is None
    assert checks.check_lockstep_step(6 + checks.LOCKSTEP_WINDOW, 5) == checks.STEP_OUT_OF_WINDOW
    assert checks.check_lockstep_step(10 ** 12, 5) == checks.STEP_OUT_OF_WINDOW
    assert checks.check_lockstep_step(3, 5) is None  # old: dropped by the caller, not counted


def test_realtime_steps_are_monotone_and_a_large_jump_is_refused():
    assert checks.check_realtime_step(10 ** 12, None, 1000) is None  # the first one sets the pace
    assert checks.check_realtime_step(11, 10, 1000) is None
    assert checks.check_realtime_step(1010, 10, 1000) is None
    assert checks.check_realtime_step(1011, 10, 1000) == checks.STEP_JUMP
    assert checks.check_realtime_step(10 ** 12, 10, 1000) == checks.STEP_JUMP


def test_stamps_far_in_the_future_or_invalid_are_absurd():
    now = 1_700_000_000 * 10 ** 9
    assert checks.check_stamp(1_700_000_000, 0, now) is None
    assert checks.check_stamp(0, 0, now) is None  # old is late, not absurd
    assert checks.check_stamp(1_700_000_000 + 3600, 0, now) == checks.BAD_STAMP
    assert checks.check_stamp(1_700_000_000, 10 ** 9, now) == checks.BAD_STAMP


def test_a_bundle_must_be_n_by_p_and_finite():
    assert checks.check_bundle(2, 3, [0.0] * 6, [0, 0], [True, True], 2, 3) is None
    assert checks.check_bundle(2, 3, [0.0] * 5, [0, 0], [True, True], 2, 3) == checks.WRONG_SIZE
    assert checks.check_bundle(3, 2, [0.0] * 6, [0, 0, 0], [True] * 3, 2, 3) == checks.WRONG_SIZE
    assert checks.check_bundle(2, 3, [math.nan] + [0.0] * 5, [0, 0], [True, True], 2, 3) == checks.NON_FINITE


def test_rejections_are_counted_by_reason_and_warned_about_once_per_period():
    rejections = checks.Rejections(warn_period=5.0)
    assert rejections.reject(checks.NON_FINITE, 0.0) is True
    assert rejections.reject(checks.NON_FINITE, 1.0) is False
    assert rejections.reject(checks.WRONG_SIZE, 1.0) is True  # another reason warns at once
    assert rejections.reject(checks.NON_FINITE, 5.0) is True
    assert rejections.fields() == ([checks.WRONG_SIZE, checks.NON_FINITE], [1, 3])
    assert rejections.total == 4
    assert checks.merge_counts(rejections.fields(), (["wrong_size"], [2])) == {"wrong_size": 3, "non_finite": 3}


def test_a_jump_confirmed_by_the_next_message_is_believed_a_lone_one_never():
    """After a cut longer than max_jump the stream resumes (one message refused); a foreign
    far-future step, repeated or not, stays refused."""
    gates = {}
    assert checks.check_realtime_step(2500, 10, 1000, gates, "state") == checks.STEP_JUMP
    assert checks.check_realtime_step(2501, 10, 1000, gates, "state") is None  # continues: a real resume
    assert gates == {}
    for _ in range(5):
        assert checks.check_realtime_step(10 ** 12, 10, 1000, gates, "state") == checks.STEP_JUMP
    assert checks.check_realtime_step(11, 10, 1000, gates, "state") is None  # the real stream goes on
    assert checks.check_realtime_step(10 ** 12, 10, 1000, gates, "bundle") == checks.STEP_JUMP  # streams apart
    assert checks.check_realtime_step(2500, 10, 1000, gates, "state") == checks.STEP_JUMP


def test_the_sequence_lock_believes_only_the_next_publication_of_the_first_writer():
    from nash_cl_ros.graph.message_checks import NOT_THE_SOURCE, SequenceLock

    lock = SequenceLock()

    def take(stream, sequence):
        reason = lock.check(stream, sequence)
        if reason is None:
            lock.took(stream, sequence)
        return reason

    assert take("state", 5) is None  # the first message locks the stream (a late joiner starts anywhere)
    assert take("state", 6) is None
    assert take("state", 1) == NOT_THE_SOURCE  # another writer counts from 1
    assert take("state", 8) == NOT_THE_SOURCE  # a gap is another writer too
    assert lock.check("state", 7) is None  # a foreign message numbered like the next one, refused on content:
    assert take("state", 7) is None  # it did not move the lock, and the real one is believed
    assert take(("control", 1), 3) is None and take(("control", 2), 9) is None  # streams apart
    assert take("state", None) is None  # no number: nothing to tell writers apart by
    lock.unlock("control")  # its sub-streams with it
    assert take(("control", 1), 1) is None and take(("control", 2), 1) is None
    assert take("state", 1) == NOT_THE_SOURCE
    lock.unlock()
    assert take("state", 1) is None
