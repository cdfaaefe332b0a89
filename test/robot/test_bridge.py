"""nash_cl_ros.robot.bridge: field paths on geometry_msgs types, the bridge's configuration, control mixing."""
import math

import numpy as np
import pytest

from nash_cl_ros.robot.bridge import BridgeConfig, ControlMixer, FieldMap, message_type
from nash_cl_ros.core.errors import ConfigError


def _type(name):
    return message_type(name, "state_type")


@pytest.mark.parametrize("name, paths, setup, expected", [
    ("geometry_msgs/msg/PoseStamped", ["position.x", "pose.position.y", "header.stamp.sec"],
     lambda m: (setattr(m.pose.position, "x", 1.5), setattr(m.pose.position, "y", -2.0),
                setattr(m.header.stamp, "sec", 7)), [1.5, -2.0, 7.0]),
    ("geometry_msgs/msg/Pose", ["position.z"], lambda m: setattr(m.position, "z", 3.0), [3.0]),
    ("geometry_msgs/msg/Twist", ["linear.x", "angular.z"],
     lambda m: (setattr(m.linear, "x", 0.5), setattr(m.angular, "z", -0.25)), [0.5, -0.25]),
    ("TwistStamped", ["linear.x", "twist.angular.z"],
     lambda m: (setattr(m.twist.linear, "x", 0.5), setattr(m.twist.angular, "z", 2.0)), [0.5, 2.0]),
    ("geometry_msgs/Point", ["x", "y", "z"], lambda m: setattr(m, "y", 4.0), [0.0, 4.0, 0.0]),
    ("geometry_msgs/msg/PointStamped", ["x", "point.y"], lambda m: setattr(m.point, "x", 1.0), [1.0, 0.0]),
    ("geometry_msgs/msg/Vector3", ["z"], lambda m: setattr(m, "z", -1.0), [-1.0]),
    ("geometry_msgs/msg/Accel", ["linear.y"], lambda m: setattr(m.linear, "y", 9.81), [9.81]),
])
def test_read_fields(name, paths, setup, expected):
    cls = _type(name)
    msg = cls()
    setup(msg)
    assert FieldMap(cls, paths, "state_fields").read(msg).tolist() == expected


def test_yaw_roll_pitch_from_quaternion():
    cls = _type("PoseStamped")
    msg = cls()
    yaw = 0.7
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    fields = FieldMap(cls, ["orientation.yaw", "orientation.roll", "orientation.pitch"], "state_fields")
    assert fields.full_paths == ("pose.orientation.yaw", "pose.orientation.roll", "pose.orientation.pitch")
    np.testing.assert_allclose(fields.read(msg), [yaw, 0.0, 0.0], atol=1e-12)


def test_write_fields_stamped_and_plain():
    cls = _type("geometry_msgs/msg/TwistStamped")
    fields = FieldMap(cls, ["linear.x", "twist.angular.z"], "command_fields", writable=True)
    msg = cls()
    fields.write(msg, [0.5, -1.0])
    assert (msg.twist.linear.x, msg.twist.angular.z) == (0.5, -1.0)
    cls = _type("geometry_msgs/msg/Vector3")
    msg = cls()
    FieldMap(cls, ["y", "x"], "command_fields", writable=True).write(msg, [2.0, 3.0])
    assert (msg.x, msg.y) == (3.0, 2.0)


@pytest.mark.parametrize("name, paths, writable, match", [
    ("PoseStamped", ["position.q"], False, r"state_fields: bad field 'position.q'.*Point has no field 'q'"),
    ("PoseStamped", ["pose.position.q"], False, r"'pose.position.q'.*no field 'q'"),
    ("PoseStamped", ["position"], False, r"'position'.*not a number, e.g. pose.position.x"),
    ("PoseStamped", ["header.frame_id"], False, r"is a string, not a number"),
    ("PoseStamped", ["position..x"], False, r"not a dotted field path"),
    ("PoseStamped", [], False, r"at least one field"),
    ("Twist", ["linear.x", "linear.x"], True, r"'linear.x' is named twice"),
    ("TwistStamped", ["linear.x", "twist.linear.x"], True, r"'twist.linear.x' is named twice"),
    ("Twist", ["angular.yaw"], False, r"Vector3 has no field 'yaw'"),
    ("PoseStamped", ["orientation.yaw"], True, r"Quaternion has no field 'yaw'"),
    ("PoseStamped", ["header.stamp.sec"], True, r"int32; command fields must be float or double"),
])
def test_bad_field_paths(name, paths, writable, match):
    parameter = "command_fields" if writable else "state_fields"
    with pytest.raises(ConfigError, match=match) as info:
        FieldMap(_type(name), paths, parameter, writable=writable)
    assert info.value.parameter == parameter


@pytest.mark.parametrize("name", ["geometry_msgs/msg/Posse", "nope_msgs/msg/Pose", "geometry_msgs/srv/Pose", "a/b/c/d", ""])
def test_bad_message_types(name):
    with pytest.raises(ConfigError, match="state_type"):
        message_type(name, "state_type")


GOOD = {
    "state_topic": "robot/odom_pose", "state_type": "geometry_msgs/msg/PoseStamped",
    "state_fields": ["position.x", "position.y"], "state_reliability": "best_effort",
    "command_topic": "robot/cmd_vel", "command_type": "geometry_msgs/msg/Twist",
    "command_fields": ["linear.x", "linear.y"], "command_frame_id": "", "command_rate": 20,
    "control_timeout": 0.5, "command_limit": 0.0, "num_players": None, "input_dims": None,
    "game.num_players": 2, "game.input_dims": [1, 1], "game.state_dim": 2, "game.name": "g",
}


def test_config_from_game_section_and_overrides():
    config = BridgeConfig.from_parameters(GOOD)
    assert (config.num_players, config.input_dims, config.command_rate, config.game_name) == (2, (1, 1), 20.0, "g")
    assert config.applied_map is None  # unset: applied_controls are the last command sent
    config = BridgeConfig.from_parameters({**GOOD, "applied_fields": ["position.z", "orientation.yaw"]})
    assert config.applied_map.full_paths == ("pose.position.z", "pose.orientation.yaw")
    config = BridgeConfig.from_parameters({**GOOD, "num_players": 1, "input_dims": [2], "game.state_dim": None})
    assert (config.num_players, config.input_dims) == (1, (2,))


@pytest.mark.parametrize("changes, parameter, match", [
    ({"game.num_players": None}, "num_players", "is not set"),
    ({"game.input_dims": None}, "input_dims", "is not set"),
    ({"num_players": 0}, "num_players", "positive integer"),
    ({"game.input_dims": [1]}, "game.input_dims", "2 positive integers"),
    ({"input_dims": [1, 0]}, "input_dims", "2 positive integers"),
    ({"game.state_dim": 3}, "state_fields", "game.state_dim = 3"),
    ({"command_fields": ["linear.x"]}, "command_fields", r"must have 2 entries \(sum of input_dims \[1, 1\]"),
    ({"state_reliability": "sometimes"}, "state_reliability", "best_effort, reliable"),
    ({"command_rate": -1.0}, "command_rate", ">= 0"),
    ({"command_rate": float("nan")}, "command_rate", "finite"),
    ({"command_rate": True}, "command_rate", "finite number"),
    ({"control_timeout": 0}, "control_timeout", "> 0"),
    ({"command_limit": -0.1}, "command_limit", ">= 0"),
    ({"state_topic": " "}, "state_topic", "non-empty"),
    ({"command_type": "Twistt"}, "command_type", "unknown message type 'Twistt'"),
    ({"applied_fields": ["position.x"]}, "applied_fields", r"must have 2 entries \(one per command component"),
    ({"applied_fields": ["position.w"]}, "applied_fields", "bad field 'position.w'"),
])
def test_config_refuses(changes, parameter, match):
    with pytest.raises(ConfigError, match=match) as info:
        BridgeConfig.from_parameters({**GOOD, **changes})
    assert info.value.parameter == parameter


def test_mixer_blocks_staleness_and_limit():
    mixer = ControlMixer([1, 2], timeout=0.5, limit=1.0)
    u, status = mixer.command(0.0)
    assert u.tolist() == [0.0, 0.0, 0.0] and status.missing == (1, 2)
    assert mixer.offer(2, 3, [0.5, -3.0], now=1.0) is None
    u, status = mixer.command(1.2)
    assert u.tolist() == [0.0, 0.5, -1.0] and status.missing == (1,) and status.stale == ()
    assert mixer.offer(1, 3, [0.25], now=1.3) is None
    u, status = mixer.command(1.6)  # player 2's control is 0.6 s old
    assert u.tolist() == [0.25, 0.0, 0.0] and status.stale == (2,) and status.newly_stale == (2,)
    u, status = mixer.command(1.7)
    assert status.newly_stale == () and mixer.stale_events == [0, 1]
    mixer.offer(2, 4, [0.1, 0.2], now=1.85)
    u, status = mixer.command(1.85)  # player 1's control is 0.55 s old
    assert u.tolist() == [0.0, 0.1, 0.2] and status.newly_fresh == (2,) and status.newly_stale == (1,)
    assert mixer.received == [1, 2] and mixer.stale_events == [1, 1]


@pytest.mark.parametrize("player, u, match", [
    (0, [1.0], "unknown player 0"), (3, [1.0], "unknown player 3"),
    (1, [1.0, 2.0], "2 components, expected m_1 = 1"), (2, [float("nan"), 0.0], "not finite"),
])
def test_mixer_refuses(player, u, match):
    mixer = ControlMixer([1, 2], timeout=0.5)
    assert match in mixer.offer(player, 0, u, now=0.0)
    assert mixer.rejected == 1 and mixer.received == [0, 0] and mixer.command(0.0)[0].tolist() == [0.0] * 3


def test_a_player_never_heard_from_holds_back_the_realtime_command_only_when_every_player_is_required():
    mixer = ControlMixer([1, 1], timeout=1.0)
    mixer.offer(1, 3, [0.5], 0.0)
    assert mixer.take_complete_step() is None  # lockstep: the robot steps on every player's control
    assert mixer.take_complete_step(every_player=False) == 3  # realtime: player 1 drives, player 2's block zero
    assert mixer.command(0.0)[0].tolist() == [0.5, 0.0]
    mixer.offer(1, 4, [0.25], 0.0)
    assert mixer.take_complete_step(every_player=False) == 4
    mixer.offer(2, 4, [1.0], 0.0)  # once heard from, player 2 is part of the set
    assert mixer.take_complete_step(every_player=False) is None  # step 4 was sent
    mixer.offer(1, 5, [0.125], 0.0)
    assert mixer.take_complete_step(every_player=False) is None  # player 2 still at step 4
    mixer.offer(2, 5, [2.0], 0.0)
    assert mixer.take_complete_step(every_player=False) == 5


def test_mixer_complete_steps():
    mixer = ControlMixer([1, 1], timeout=1.0)
    mixer.offer(1, 5, [1.0], 0.0)
    assert mixer.take_complete_step() is None
    mixer.offer(2, 4, [1.0], 0.0)
    assert mixer.take_complete_step() is None
    mixer.offer(2, 5, [1.0], 0.0)
    assert mixer.take_complete_step() == 5
    assert mixer.take_complete_step() is None  # once per step
    mixer.offer(1, 5, [2.0], 0.0)
    assert mixer.take_complete_step() is None
    mixer.offer(1, 6, [2.0], 0.0)
    mixer.offer(2, 6, [2.0], 0.0)
    assert mixer.take_complete_step() == 6


def test_joint_state_by_name_in_any_order_and_array_commands():
    from nash_cl_ros.robot.bridge import MissingEntry

    cls = message_type("sensor_msgs/msg/JointState", "state_type")
    fields = FieldMap(cls, ["position[shoulder]", "position[elbow]", "velocity[shoulder]", "velocity[elbow]"], "state_fields")
    msg = cls(name=["elbow", "shoulder"], position=[2.0, 1.0], velocity=[-2.0, -1.0])
    assert fields.read(msg).tolist() == [1.0, 2.0, -1.0, -2.0]
    msg = cls(name=["wrist", "shoulder", "elbow"], position=[9.0, 1.5, 2.5], velocity=[9.0, -1.5, -2.5])
    assert fields.read(msg).tolist() == [1.5, 2.5, -1.5, -2.5]  # the order changed between messages
    with pytest.raises(MissingEntry, match="elbow"):
        fields.read(cls(name=["shoulder"], position=[1.0], velocity=[1.0]))
    with pytest.raises(ConfigError, match=r"^state_fields: bad field 'positon\[shoulder\]'"):
        FieldMap(cls, ["positon[shoulder]"], "state_fields")
    array = message_type("std_msgs/msg/Float64MultiArray", "command_type")
    command = FieldMap(array, ["data[1]", "data[0]"], "command_fields", writable=True)
    out = array()
    command.write(out, [0.5, -0.25])
    assert list(out.data) == [-0.25, 0.5]
    with pytest.raises(ConfigError, match="index"):
        FieldMap(array, ["data[shoulder]"], "command_fields", writable=True)
    with pytest.raises(ConfigError, match="named twice"):
        FieldMap(array, ["data[0]", "data[0]"], "command_fields", writable=True)


def test_a_lockstep_steps_command_holds_every_players_control_however_late_it_came():
    # Player 1's control of step 0 came 5 s before player 2's (started late, or a loaded
    # machine): the step's command is both controls, as the in-process run applies them.
    mixer = ControlMixer([1, 1], timeout=0.5)
    mixer.offer(1, 0, [0.5], now=0.0)
    mixer.offer(2, 0, [-0.25], now=5.0)
    assert mixer.take_complete_step() == 0
    assert mixer.command(5.0, timeout=False)[0].tolist() == [0.5, -0.25]
    assert mixer.command(5.0)[0].tolist() == [0.0, -0.25]  # realtime: player 1 is stale
