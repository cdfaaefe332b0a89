"""Assembling and running runs: ``assemble`` (learners, identifiers and noise from a
GameConfig), ``simulator`` (serial, Euler or RK4), ``batched`` (many runs as one array
program), ``agents`` (one player's or the plant's part of a run, as the graph's nodes hold it),
``divergence`` (the run's bounds) and ``step_limit`` (the largest stable learning step).

May import: ``core.errors``, ``core.games``, ``core.learning``, ``core.analysis``, ``core.config``.
"""
