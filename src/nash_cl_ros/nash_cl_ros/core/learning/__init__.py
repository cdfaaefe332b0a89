"""The learning laws of the paper: ``learner`` (Bellman errors, eqs. deltaiHat, CriticUpdate,
ActorUpdate, vectorised over players and extrapolation points), ``identifier`` (the
concurrent-learning drift identifier), ``naive`` (a line-by-line transcription kept as a
reference) and ``settling`` (whether the weights have stopped moving).

May import: ``core.errors``, ``core.games``.
"""
