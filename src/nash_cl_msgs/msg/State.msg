# State of the simulated plant at one control step of the nash_cl differential game.
# Published by the plant node once per step; players compute their controls from it.
# header.stamp: ROS time when the message was published; header.frame_id: the game name.
std_msgs/Header header
# Control step k (0 = initial condition).
uint64 step
# Simulated time t_k = k * time_step, in seconds.
float64 time
# State vector x(t_k), length n.
float64[] x
# Inputs the plant applied from the previous step to this one (u_i of step k - 1), every
# player's concatenated in player order (sum of m_i values); empty in State 0. A player's
# drift identifier learns from these, so it needs no other player's control or identifier.
float64[] applied_controls
# Controls the plant refused before use (nash_cl_ros.core.message_checks), by reason:
# rejected_counts[k] messages for reason rejected_reasons[k], since its start (empty if none).
string[] rejected_reasons
uint64[] rejected_counts
# Realtime: samples this state's source (the plant, or the robot side) took while still
# holding a command for a sample older than the one before (the controls of sample k had not
# arrived before sample k + 1): late_samples of them in all, late_by_player[i] for player i + 1
# (empty in lockstep and until the first sample with every player's control).
uint64 late_samples
uint64[] late_by_player
