"""Typed configuration read once from a ROS 2 params file: ``sections`` (the dataclasses of the
game, the run and each player's learner, and reading a params file), ``values`` (reading one
typed, checked value out of a params tree) and ``generated`` (N-player LQ games for benchmarks).

May import: ``core.errors``, ``core.games``, ``core.learning``.
"""
