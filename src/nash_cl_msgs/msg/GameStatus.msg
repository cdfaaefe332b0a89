# Status of the game as seen by the coordinator node.
# header.stamp: ROS time when published; header.frame_id: the game name.
std_msgs/Header header
# Current control step k.
uint64 step
# Simulated time t_k = k * time_step, in seconds.
float64 time
# Synchronisation mode: "lockstep" (every step waits for all players) or "realtime".
string mode
# "waiting" (for players to appear), "running", "finished" or "diverged" (see `diverged`).
string state
# Number of players N in the game.
uint32 num_players
# Numbers (1..N) of players never heard from.
uint32[] missing_players
# Numbers (1..N) of players with no weights within the staleness limit.
uint32[] stale_players
# Messages the coordinator refused before use (nash_cl_ros.core.message_checks), by reason:
# rejected_counts[k] messages for reason rejected_reasons[k], since its start.
string[] rejected_reasons
uint64[] rejected_counts
# Publishers on a stream other than its own source ("topic: node (gid)"): actor_weights of
# player i from a node other than player_i, a second state publisher, a second coordinator.
string[] source_conflicts
# With state "diverged": the Divergence that ended the run (one entry; empty otherwise). Every
# node stops on it and exits with code 1.
Divergence[] diverged
