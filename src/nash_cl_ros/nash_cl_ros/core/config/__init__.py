"""Typed configuration read once from a ROS 2 params file: ``schema`` (every key once: type,
default, bounds, meaning; the docs tables), ``values`` (the readers of one typed, checked value),
``sections`` (the dataclasses of the game, the run and each player's learner, read through the
schema, and reading a params file), ``params_file`` (what rcl refuses in a params file, and the
normalised copy it takes) and ``generated`` (N-player LQ games for benchmarks).

May import: ``core.errors``, ``core.games``, ``core.learning``.
"""
