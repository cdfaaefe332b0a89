"""Offline analysis of a game and of learned weights: ``references`` (coupled Riccati
solutions, known W*), ``policy_cost`` (a policy profile's cost), ``best_response`` and
``nash_gap`` (each player's ε from deviating alone).

May import: ``core.errors``, ``core.games``.
"""
