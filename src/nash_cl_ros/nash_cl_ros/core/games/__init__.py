"""The game: ``game.Game`` (dynamics ẋ = f(x) + Σ g_i(x) u_i, costs r_i, the policy of eq. Vu),
the plant models it is built from (``models``) and the polynomial basis σ (``basis``).

May import: ``core.errors``.
"""
