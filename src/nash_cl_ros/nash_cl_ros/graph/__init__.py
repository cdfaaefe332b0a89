"""The game's ROS 2 node graph: the plant, player and coordinator nodes, and what only they use.

Here live one module per node (``plant_node``, ``player_node``, ``coordinator_node``), the topic
contract and its QoS profiles (``topics``), the declaration and validation of ROS parameters
(``params``), message helpers (``messages``), the input guard (``input_guard``), a node's
life (``lifecycle``: executor, scheduling, stop request, peer wait, finish, exit codes), the one
node runner that hosts one node or several in a process (``process``), the bounded teardown
(``teardown``) and the one supervisor of node processes (``supervisor``: start, stop with bounded
waits, stack dumps, CPU seconds, the executable lookup). A player's path from state to control:
``player_node.PlayerNode`` takes ``State`` → ``core.runs.agents.PlayerAgent.control`` (eq. Vu) →
``Control``; its learning step is ``PlayerAgent.update`` (``core.learning.learner``).

May import: ``core``, rclpy and the message packages. Never ``robot``, ``recording``, ``cli``,
``bench`` or the launcher.
"""
