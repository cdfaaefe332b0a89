"""Recordings of learning runs: the rosbag2/MCAP format, the nodes that write and replay them,
loading a recording for analysis, and the report plots.

``bag`` writes and reads rosbag2 bags (``metadata.yaml`` + MCAP, profile ``ros2``) exactly as
rosbag2 does; ``recorder_node`` records every graph topic; ``replay_node`` republishes a
recording with its timing; ``load`` turns a bag into arrays (``Recording``); ``report`` plots
it to PNG.

May import: ``core`` and ``graph`` (topic names, scheduling, the teardown). Never ``robot``,
``cli``, ``bench`` or the launcher.
"""
