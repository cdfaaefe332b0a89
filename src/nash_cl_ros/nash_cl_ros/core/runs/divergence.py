"""Whether a learning run is still a run: the bounds it must stay within, and the verdict.

Only a non-finite value used to end a run, so a closed loop that grew to |x| = 1e25 was
reported as a result. Every place a run happens (the simulator, the plant and player nodes,
relearn) checks the state, the weights, the least-squares gains and theta_hat against the
bounds here, and a run that leaves one ends as a ``Divergence``: when, which quantity, its
value and the bound. ``RunBounds.of`` derives the defaults from the game:

* state: ``STATE_BOUND_FACTOR`` times the largest of |x(0)|_inf and every player's
  extrapolation box (the region the learner was asked to know), ``run.state_bound`` if set;
* weights: ``WEIGHT_BOUND_FACTOR`` times the largest of 1, |W_c(0)|, |W_a(0)| and |W*| where
  known, ``run.weight_bound`` if set (an Euler step the laws cannot take grows them
  geometrically, so any large bound catches it within a few steps);
* Gamma: ``GAMMA_BOUND_FACTOR`` times Gamma_bar (saturation freezes ||Gamma|| just past
  Gamma_bar, so only a broken step gets this far);
* theta_hat: ``WEIGHT_BOUND_FACTOR`` times the largest of 1 and |theta_hat(0)|.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STATE_BOUND_FACTOR = 100.0  # x(0) and the extrapolation box are the scale the user chose for the state
WEIGHT_BOUND_FACTOR = 1e6  # weights and theta_hat: far from any learned value, reached in a few unstable steps
GAMMA_BOUND_FACTOR = 10.0  # ||Gamma|| may pass Gamma_bar by one step's increment before it is frozen

HINT = ("a smaller learner.eta_a1 or run.time_step (in realtime a higher --learning-rate), "
        "or a stabilising learner.actor_initial, usually helps")


@dataclass(frozen=True)
class Divergence:
    """A run that left its bounds: at ``time`` (s), ``what`` had ``value`` > ``bound``."""

    time: float
    what: str
    value: float
    bound: float

    def as_dict(self) -> dict:
        return {"time": float(self.time), "what": self.what, "value": float(self.value), "bound": float(self.bound)}

    @classmethod
    def from_dict(cls, data: dict) -> "Divergence":
        return cls(float(data["time"]), str(data["what"]), float(data["value"]), float(data["bound"]))

    def line(self) -> str:
        """The one line a user reads."""
        return (f"diverged at t = {self.time:.6g} s: {self.what} reached {self.value:.3g}, beyond its bound "
                f"{self.bound:.3g}; {HINT}")


def _largest(*arrays) -> float:
    values = [float(np.max(np.abs(np.asarray(a, dtype=float)))) for a in arrays if np.asarray(a).size]
    return max(values, default=0.0)


@dataclass(frozen=True)
class RunBounds:
    """The bounds of one run; arrays per local player (rows of the learner's state).
    ``state`` is inf where only a non-finite state counts (see ``of``)."""

    state: float
    weights: float
    gamma: np.ndarray  # (P,) bound on max |Gamma_i entries| (<= ||Gamma_i||_2 for symmetric Gamma)
    theta: float
    players: tuple  # 1-based numbers of the local players, for the message

    @classmethod
    def of(cls, config, players=None) -> "RunBounds":
        """The bounds of ``config``'s run for the players ``players`` (0-based; default every
        player whose settings ``config`` holds)."""
        run = config.run
        known = [config.players[i] for i in range(config.game.num_players) if config.players[i] is not None]
        players = [i for i in range(config.game.num_players) if config.players[i] is not None] if players is None else list(players)
        boxes = [spec.extrapolation.build(config.game.state_dim) for spec in known]
        # A node that knows no player's settings (the plant) cannot know the boxes: it holds the
        # state to run.state_bound only, else to finite values, and the players (who take every
        # state) hold it to the default.
        state = run.state_bound or (STATE_BOUND_FACTOR * max(_largest(run.initial_state, *boxes), 1.0 / STATE_BOUND_FACTOR)
                                    if known else math.inf)
        ideal = [w for w in config.game.ideal_weights if w is not None]  # a W* given in the params file
        weights = run.weight_bound or WEIGHT_BOUND_FACTOR * max(
            1.0, _largest(*[s.critic_initial for s in known], *[s.actor_initial for s in known], *ideal))
        theta = WEIGHT_BOUND_FACTOR * max(1.0, _largest(*[s.identifier.theta_initial for s in known]))
        gamma = np.array([GAMMA_BOUND_FACTOR * config.players[i].gains.gamma_max for i in players])
        return cls(state, weights, gamma, theta, tuple(i + 1 for i in players))

    def check_state(self, time: float, state) -> Divergence | None:
        value = float(abs(state).max())
        if not (value <= self.state and math.isfinite(value)):  # NaN fails too
            return Divergence(time, "the state |x|_inf", _finite_or_inf(value), self.state)
        return None

    def flat_bounds(self, basis_size: int) -> np.ndarray:
        """The bound of every entry of a LearnerState's flat array (critic, Gamma, actor rows of
        the local players): the learning is inside when each |entry| is within its own."""
        rows, square = len(self.gamma) * basis_size, basis_size * basis_size
        return np.concatenate([np.full(rows, self.weights), np.repeat(self.gamma, square), np.full(rows, self.weights)])

    def check_learning(self, time: float, critic, gamma, actor, theta=None) -> Divergence | None:
        """``critic``, ``actor`` (P, p), ``gamma`` (P, p, p) of the local players; ``theta``:
        their theta_hat (any shape), or None."""
        # Every step of a run calls this, and nearly always everything is inside: one cheap
        # test of all of it first (ndarray methods; a NaN fails the comparison), the search
        # for what left its bounds only then.
        if abs(critic).max() <= self.weights and abs(actor).max() <= self.weights and \
                (abs(gamma).reshape(gamma.shape[0], -1).max(axis=1) <= self.gamma).all() and \
                (theta is None or not np.size(theta) or np.abs(theta).max() <= self.theta):
            return None
        for name, values in (("critic weights", critic), ("actor weights", actor)):
            rows = np.max(np.abs(values), axis=1)
            bad = np.flatnonzero(~(rows <= self.weights))
            if bad.size:
                return Divergence(time, f"player {self.players[bad[0]]}'s {name} |W|_inf", _finite_or_inf(rows[bad[0]]), self.weights)
        rows = np.max(np.abs(gamma.reshape(gamma.shape[0], -1)), axis=1)
        bad = np.flatnonzero(~(rows <= self.gamma))
        if bad.size:
            return Divergence(time, f"player {self.players[bad[0]]}'s least-squares gain |Gamma|_max",
                              _finite_or_inf(rows[bad[0]]), float(self.gamma[bad[0]]))
        if theta is not None and np.size(theta):
            value = float(np.max(np.abs(theta)))
            if not value <= self.theta:
                return Divergence(time, "the drift estimate |theta_hat|_inf", _finite_or_inf(value), self.theta)
        return None


def _finite_or_inf(value: float) -> float:
    return value if math.isfinite(value) else math.inf


class DivergedError(FloatingPointError):
    """Raised by a step that left the run's bounds (``core.runs.agents``); carries the verdict."""

    def __init__(self, divergence: Divergence):
        self.divergence = divergence
        super().__init__(divergence.line())
