"""core.learning.settling: settled is a learner that learned and came to rest, never one whose
weights did not move at all."""
import numpy as np

from nash_cl_ros.core.learning.settling import SettleMeter, never_started


def test_a_learner_whose_rates_are_zero_all_window_never_started_and_is_not_settled():
    meter = SettleMeter(3, duration=1.0)
    zero, small = np.zeros((3, 2)), np.array([[1e-6, 0.0], [0.0, 0.0], [0.5, 0.0]])
    for t in np.linspace(0.9, 1.0, 11):
        meter.observe(t, zero, small)  # critic rates zero; actor rates: player 1 tiny, 2 zero, 3 large
    rate, settled = meter.result(np.ones((3, 2)), tolerance=1e-2)
    assert settled.tolist() == [True, False, False]
    assert never_started(rate).tolist() == [False, True, False]


def test_no_window_no_verdict():
    meter = SettleMeter(1, duration=1.0)
    meter.observe(0.5, np.ones((1, 2)), np.ones((1, 2)))  # before the last tenth
    assert meter.result(np.zeros((1, 2)))[1].tolist() == [False]
