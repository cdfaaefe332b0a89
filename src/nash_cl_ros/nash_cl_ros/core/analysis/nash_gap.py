"""How far from Nash: each player's gain from deviating while the others keep their policies.

For feedback policies u_j = -1/2 R_jj^-1 g_j' sigma_j'^T W_aj (eq. Vu) the policies form an
eps-Nash equilibrium with eps_i = J_i(u_i, u_-i) - inf_{u_i'} J_i(u_i', u_-i). Per player,
averaged over a set of initial states:

* J_i: the closed loop and r_i integrated by DOP853 (``policy_cost``), horizon extended until
  the estimated remaining cost is negligible;
* the best response two ways (``best_response``): exactly by one CARE where the game is LQ
  with linear policies (method "riccati"), and numerically by single shooting for any
  control-affine game (always computed, ``epsilon_numerical``). The numerical value is the
  improvement of one feasible deviation: a LOWER bound on eps_i (the player gains at least
  this much), accurate to the reported tolerance.

eps_i is zero at a feedback-Nash equilibrium (where the critic V_i = W_i' sigma_i, eq. Vi, is
the value); a learned policy's eps_i says, in units of cost, what is left to gain.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .best_response import ShootingSettings, numerical_best_response, riccati_best_response
from ..errors import ConfigError
from ..games.game import Game
from .policy_cost import ClosedLoop, policy_costs

STATE_SETS = ("run", "grid", "random:N")
GRID_COUNT = 3  # points per axis of the --states grid (the origin, where J = 0, left out)


@dataclass(frozen=True)
class NashGapSettings:
    rtol: float = 1e-10  # solve_ivp, the cost J_i of the policies
    atol: float = 1e-12
    tail_tolerance: float = 1e-10  # remaining cost after the horizon, relative to J_i
    shooting: ShootingSettings = field(default_factory=ShootingSettings)


@dataclass
class PlayerGap:
    player: int  # 1-based
    cost: float  # mean J_i over the states
    best_response_cost: float  # mean J_i of the best response (Riccati where it applies)
    epsilon: float  # cost - best_response_cost
    relative_epsilon: float  # epsilon / cost
    method: str  # "riccati" or "numerical": where epsilon comes from
    epsilon_numerical: float  # the shooting method's improvement (a lower bound on eps_i)
    tolerance: float  # |change of epsilon_numerical| at the last grid doubling
    epsilon_riccati: Optional[float] = None

    def as_json(self) -> dict:
        return {
            "player": self.player, "cost": self.cost, "best_response_cost": self.best_response_cost,
            "epsilon": self.epsilon, "relative_epsilon": self.relative_epsilon, "method": self.method,
            "epsilon_numerical": self.epsilon_numerical, "tolerance": self.tolerance,
        }


@dataclass
class NashGap:
    states: np.ndarray  # (M, n)
    players: list  # PlayerGap per player
    horizon: float  # s, of the cost integration and of the shooting grid
    tail: float  # largest estimated remaining cost after the horizon, relative to J_i
    grid_steps: int  # intervals of the final shooting grid
    converged: bool  # the shooting reached its tolerance


def policy_game(game: Game, input_gains_hat) -> Game:
    """The game whose eq. Vu gives the policies the players applied: where players identified
    their input gains (``input_gains_hat[i]``, player i's theta_g_hat of every g_j, or None),
    g_j is player j's own estimate of it (what its policy used), f and the costs the game's.
    Unchanged when no player identified them."""
    import dataclasses

    from ..games.input_gains import EstimatedInputsModel, InputGainBasis

    if input_gains_hat is None or all(g is None for g in input_gains_hat):
        return game
    basis = InputGainBasis.of(game.model)
    if basis is None or basis.given is None:
        raise ConfigError("input_gains_hat", "the game's g_i have no parameterisation to put the identified ones in")
    blocks = basis.split(basis.given)
    for j, estimate in enumerate(input_gains_hat):
        if estimate is not None and len(estimate):
            estimate = np.asarray(estimate, dtype=float)
            if estimate.shape != (basis.size,):
                raise ConfigError("input_gains_hat", f"player {j + 1}: needs {basis.size} values, got {estimate.size}")
            blocks[j] = basis.split(estimate)[j]
    return dataclasses.replace(game, model=EstimatedInputsModel(game.model, basis, np.concatenate(blocks)))


def nash_gap(game: Game, actor_weights, states, settings: NashGapSettings = NashGapSettings(),
             progress: Optional[Callable[[str], None]] = None) -> NashGap:
    """eps_i of the actor weights (N, p) for every player, averaged over ``states`` (M, n)."""
    say = progress or (lambda _message: None)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    if states.shape[1] != game.state_dim or len(states) == 0:
        raise ConfigError("states", f"must be M x {game.state_dim}, got shape {states.shape}")
    closed_loop = ClosedLoop(game, actor_weights)
    costs = policy_costs(closed_loop, states, settings.rtol, settings.atol, settings.tail_tolerance)
    mean_cost = costs.costs.mean(axis=0)
    tail = float((costs.tail / np.maximum(costs.costs, 1e-300)).max())
    say(f"cost of the policies from {len(states)} state(s) (DOP853, rtol {settings.rtol:g}): "
        f"J = [{', '.join(f'{c:.8g}' for c in mean_cost)}] over {costs.horizon:.3g} s, "
        f"max |x(T)| {costs.final_state_norm.max():.2e}, remaining cost {tail:.1e} relative")
    riccati = []
    for i in range(game.num_players):
        exact = riccati_best_response(closed_loop, i, states)
        riccati.append(None if exact is None else float(exact.mean()))
        if exact is not None:
            say(f"player {i + 1}: Riccati best response J_br = {riccati[-1]:.8g}")
    say(f"numerical best responses of all {game.num_players} players (single shooting, L-BFGS-B)")
    numerical = numerical_best_response(
        closed_loop, states, costs.horizon, costs.local_values, mean_cost, settings.shooting, progress=say
    )
    players = []
    for i in range(game.num_players):
        cost = float(mean_cost[i])
        eps_numerical = float(numerical.improvement[i].mean())
        if riccati[i] is not None:
            method, best = "riccati", riccati[i]
        else:
            method, best = "numerical", cost - eps_numerical
        epsilon = cost - best
        players.append(PlayerGap(
            player=i + 1, cost=cost, best_response_cost=best, epsilon=epsilon,
            relative_epsilon=epsilon / cost if cost > 0 else float("nan"), method=method,
            epsilon_numerical=eps_numerical, tolerance=float(numerical.tolerance[i]),
            epsilon_riccati=None if riccati[i] is None else epsilon,
        ))
    return NashGap(states, players, costs.horizon, tail, numerical.grid_steps, numerical.converged)


def check_state_set(which: str) -> None:
    """Raise ConfigError unless ``which`` is run, grid or random:N with N a positive integer."""
    if which in ("run", "grid"):
        return
    if not which.startswith("random:"):
        raise ConfigError("--states", f"must be one of {', '.join(STATE_SETS)}, got {which!r}")
    count = which.partition(":")[2]
    if not count.isdigit() or int(count) < 1:
        raise ConfigError("--states", f"random:N needs a positive integer N, got {which!r}")


def evaluation_states(which: str, initial_state, low=None, high=None) -> np.ndarray:
    """``run``: the run's x(0); ``grid``: 3 points per axis of the box [low, high] without the
    origin; ``random:N``: N seeded uniform samples in the box."""
    check_state_set(which)
    if which == "run":
        return np.atleast_2d(np.asarray(initial_state, dtype=float))
    if low is None or high is None:
        raise ConfigError("--states", f"{which} needs an extrapolation box (a player's extrapolation low/high); this config has none")
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    if which == "grid":
        axes = [np.linspace(lo, hi, GRID_COUNT) for lo, hi in zip(low, high)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(low))
        return grid[np.linalg.norm(grid, axis=1) > 0]
    return np.random.default_rng(0).uniform(low, high, size=(int(which.partition(":")[2]), len(low)))


def to_json(gap: NashGap) -> dict:
    return {"states": [[float(v) for v in x] for x in gap.states], "players": [p.as_json() for p in gap.players]}


def format_table(gap: NashGap) -> str:
    lines = [
        f"nash gap over {len(gap.states)} initial state(s), horizon {gap.horizon:.3g} s "
        f"(remaining cost {gap.tail:.1e} relative), shooting grid {gap.grid_steps} steps"
        + ("" if gap.converged else " (NOT converged to its tolerance)"),
        "eps_i = J_i - best-response J_i: what player i gains by deviating alone (numerical: a lower bound)",
        f"{'player':>6} {'J_i':>13} {'best resp. J_i':>15} {'eps_i':>11} {'eps_i / J_i':>11} {'method':>9} "
        f"{'eps_i numer.':>12} {'tolerance':>9}",
    ]
    for p in gap.players:
        lines.append(
            f"{p.player:>6} {p.cost:13.8g} {p.best_response_cost:15.8g} {p.epsilon:11.3e} {p.relative_epsilon:11.3e} "
            f"{p.method:>9} {p.epsilon_numerical:12.3e} {p.tolerance:9.1e}"
        )
    return "\n".join(lines)
