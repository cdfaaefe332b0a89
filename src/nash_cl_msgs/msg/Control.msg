# Control input of one player, computed from the state of step `step`.
# u_i = -1/2 R_ii^-1 g_i(x_k)^T sigma_i'(x_k)^T W_ai  (actor weights W_ai, basis gradient sigma_i').
# header.stamp: ROS time when published; header.frame_id: the game name.
std_msgs/Header header
# Player number i, 1..N (as in the paper and the params-file sections player_i).
uint32 player
# Step k of the state this control was computed from.
uint64 step
# Control vector u_i, length m_i.
float64[] u
