# Actor weights W_ai of one player, as published by that player after its learning update.
# The player's control is u_i = -1/2 R_ii^-1 g_i(x)^T sigma_i'(x)^T W_ai.
# header.stamp: ROS time when published; header.frame_id: the game name.
std_msgs/Header header
# Player number i, 1..N (as in the paper and the params-file sections player_i).
uint32 player
# Weights valid at step k, i.e. after k learning updates.
uint64 step
# Actor weight vector W_ai, length p (size of the basis sigma).
float64[] actor_weights
