"""The bridge between the game graph and a real robot's geometry_msgs topics.

``bridge`` maps field paths of geometry_msgs messages (pose, twist, …) onto the game's state
vector and the players' controls onto a command message (pure, no node); ``robot_bridge_node``
is the ROS node that runs that mapping in place of the ``plant``.

May import: ``core`` and ``graph`` (the topic contract, the teardown). Never ``recording``,
``cli``, ``bench`` or the launcher.
"""
