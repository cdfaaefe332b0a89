"""nash_cl: online learning of feedback-Nash policies for N-player differential games, as a
ROS 2 node graph (Kamalapurkar, Klotz & Dixon's concurrent-learning actor-critic-identifier).

Layers, lowest first; a module imports only from its own layer or a lower one
(``test/test_layers.py`` keeps it so):

* ``core``: the mathematics, numpy/scipy only, no ROS.
* ``graph``: the game's ROS nodes (plant, player, coordinator), topics, parameters.
* ``robot``, ``recording`` and ``sweep``: the robot bridge; rosbag2/MCAP recordings, replay, reports;
  sweeps of many learning runs (local processes or a Dask cluster).
* ``bench`` and ``launch`` (a whole game as processes, ``scripts/run_game.sh``).
* ``cli``: the ``python -m nash_cl_ros`` subcommands; ``__main__`` dispatches to them.
"""
__version__ = "0.1.0"
