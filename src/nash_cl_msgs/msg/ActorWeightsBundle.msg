# Actor weights of all players collected into one message for step `step`,
# so that every player's critic can use the other players' current policies.
# header.stamp: ROS time when published; header.frame_id: the game name.
std_msgs/Header header
# The bundle is for step k.
uint64 step
# Number of players N (rows of actor_weights).
uint32 num_players
# Basis size p (columns of actor_weights).
uint32 basis_size
# Row-major num_players x basis_size matrix; row r holds W_aj of player j = r + 1
# (zeros where present[r] is false).
float64[] actor_weights
# source_steps[r]: step of the weights in row r; equals `step` in lockstep mode.
uint64[] source_steps
# present[r]: whether player r + 1 has published weights at all.
bool[] present
