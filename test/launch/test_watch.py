"""run_game's watch believes a state only if it fits the game and a step the run can reach."""
from nash_cl_msgs.msg import State

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.launch.watch import Monitor
from support.paths import ROOT


def _state(step):
    return State(step=step, time=step * 1e-3, x=[0.01, -0.01, 0.0, 0.0], applied_controls=[0.0, 0.0])


def test_realtime_steps_count_from_the_first_state_as_a_robot_bridge_numbers_its_own(ros_context):
    """A robot bridge numbers its states from its own start, long before the game's: in realtime
    the first state of any step is taken and the bound is a span from it; in lockstep the
    plant's steps end at run.num_samples."""
    config = load_params_file(ROOT / "config" / "robot_two_link_arm.yaml", {"mode": "realtime", "duration": 0.5})
    monitor = Monitor(ros_context, "/nash_cl_watch_test", 2, True, config)
    span = 2 * 500 + 1000
    try:
        monitor._on_state(_state(50_000))  # the bridge ran for 50 s before the players came
        monitor._on_state(_state(50_000 + span))
        assert monitor.state.step == 50_000 + span and monitor.refused_states == 0
        monitor._on_state(_state(50_000 + span + 1))  # beyond what the run can reach from its first state
        assert monitor.state.step == 50_000 + span and monitor.refused_states == 1
    finally:
        monitor.node.destroy_node()
        monitor.state_node.destroy_node()
    lockstep = Monitor(ros_context, "/nash_cl_watch_test", 2, False, load_params_file(ROOT / "config" / "robot_two_link_arm.yaml", {"duration": 0.5}))
    try:
        lockstep._on_state(_state(501))
        assert lockstep.state is None and lockstep.refused_states == 1
        lockstep._on_state(_state(500))
        assert lockstep.state.step == 500
    finally:
        lockstep.node.destroy_node()
        lockstep.state_node.destroy_node()
