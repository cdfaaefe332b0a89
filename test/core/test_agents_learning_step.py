"""PlayerAgent.observe(..., learning_step=): a realtime robot's samples, numbered one by one but
``learning_step`` = their time over run.time_step, are learned over as the Euler steps since the
sample before, at each sample's state: exactly the updates taken one by one (the graph's
realtime player on a robot sampling slower than run.time_step)."""
import numpy as np

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.runs.agents import PlayerAgent

from support.paths import TWO_PLAYER


def test_samples_numbered_by_time_sub_step_between_them_exactly():
    config = load_params_file(TWO_PLAYER, {"duration": 1.0})
    h, every = config.run.time_step, 5  # a robot sampling at 200 Hz, the laws at 1 kHz
    buffered, one_by_one = PlayerAgent(config, 0), PlayerAgent(config, 0)
    bundle = np.array([config.players[i].actor_initial for i in range(2)], dtype=float)
    rng = np.random.default_rng(3)
    states = rng.uniform(-1, 1, size=(12, 2))
    for k, x in enumerate(states):
        buffered.observe(k, x, [], time=k * every * h, learning_step=k * every)
        if k % 3 == 2:  # a pass every third sample: each of its samples is `every` steps at its state
            buffered.learn(bundle, diagnostics=False)
    buffered.learn(bundle, diagnostics=False)
    # The first sample is its own step; each later one the `every` steps since the one before, at
    # its state (PlayerAgent.learn's rule for the steps between two samples).
    one_by_one.update(states[0], bundle, h, diagnostics=False)
    for x in states[1:]:
        for _ in range(every):
            one_by_one.update(x, bundle, h, diagnostics=False)
    assert buffered.step == one_by_one.step == (len(states) - 1) * every + 1
    for a, b in zip((buffered.learning.critic, buffered.learning.gamma, buffered.learning.actor),
                    (one_by_one.learning.critic, one_by_one.learning.gamma, one_by_one.learning.actor)):
        assert np.array_equal(a, b)
