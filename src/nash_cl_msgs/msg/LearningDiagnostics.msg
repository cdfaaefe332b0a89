# Learning state of one player after `step` learning updates (concurrent-learning
# actor-critic). Published by the player node for monitoring and recording.
# header.stamp: ROS time when published; header.frame_id: the game name.
std_msgs/Header header
# Player number i, 1..N (as in the paper and the params-file sections player_i).
uint32 player
# Learning state after `step` updates.
uint64 step
# Critic weights W_ci, length p.
float64[] critic_weights
# Actor weights W_ai, length p.
float64[] actor_weights
# Least-squares gain Gamma_i, row-major p x p.
float64[] gamma
# Approximate Bellman error delta_i on the trajectory (at the current state).
float64 bellman_error
# RMS of the Bellman errors delta_i^k over the extrapolation points.
float64 bellman_error_extrapolation_rms
# cx = lambda_min(sum_k omega_k omega_k^T / rho_k) / M_xi over the extrapolation points
# (excitation level required by Assumption 1; > 0 means the condition holds).
float64 cx
# Rank of that matrix (full rank = p).
uint32 rank
# Spectral norm of Gamma_i.
float64 gamma_norm
# Realtime mode: number of steps computed with missing or stale inputs.
uint64 late_steps
# Number of messages detected as lost (gaps in received steps).
uint64 lost_messages
# Drift identifier (theta_hat empty and the rest zero where the player knows f):
# the estimate theta_hat of f(x) = Y(x) theta, q values.
float64[] theta_hat
# Smallest and largest eigenvalue of the history stack's sum_j Y_j^T Y_j (the identifier's
# counterpart of cx), its rank (full rank = q) and the number of pairs it holds.
float64 identifier_lambda_min
float64 identifier_lambda_max
uint32 identifier_rank
uint32 identifier_stack_count
# Whether the player adds its finite excitation at this step.
bool identifier_excitation_active
# Whether the stack identifies theta: full rank and lambda_min / lambda_max at least the threshold.
bool identifier_identified
# Input gains g_i = G_i(x) theta_g (nash_cl_ros.core.games.input_gains), player 1 first: the
# estimate theta_g_hat the player uses (input_gains_identified, identifier.identify_inputs), else
# the data's least-squares fit of the given g_i (empty until the joint data are well conditioned,
# and where the model's g_i have no parameterisation); input_gain_mismatch: per player,
# |given - fit| / |fit| (empty with identify_inputs or without a fit).
float64[] input_gains_hat
bool input_gains_identified
float64[] input_gain_mismatch
# Messages this player refused before use (nash_cl_ros.core.message_checks), by reason:
# rejected_counts[k] messages for reason rejected_reasons[k] (wrong_size, non_finite,
# bad_player, step_out_of_window, step_jump, duplicate_conflict, bad_stamp), since its start.
string[] rejected_reasons
uint64[] rejected_counts
# Publishers seen on a stream besides the one this player locked onto ("topic: node (gid)").
string[] source_conflicts
# The player's last learning state of the run: sent when the game has finished (realtime: on
# the coordinator's "finished"; lockstep: the diagnostics of the last step). The coordinator
# ends a realtime run once every present player's final diagnostics are in.
bool final
# Empty, or the one Divergence that ended this player's run (its weights, gain or theta_hat, or
# the state it took, left their bounds); these diagnostics are then its last.
Divergence[] diverged
# The largest max(|dW_c/dt|, |dW_a/dt|) over the last tenth of the run so far (1/s; 0 before it
# begins), and whether it stays below run.settle_tolerance x max(1, |W_c|): a settled player.
float64 settle_rate
bool settled
# Realtime: seconds of samples the player's last learning pass started behind the newest
# (its buffer's backlog: no sample is dropped), and the latency from a state's header stamp
# to the publication of this player's control for it (s; mean, 99th percentile from a
# histogram of 0.1 ms bins, maximum) over latency_count controls since its start.
float64 learning_lag
float64 latency_mean
float64 latency_p99
float64 latency_max
uint64 latency_count
