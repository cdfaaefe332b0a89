"""Typed configuration, parsed and validated once from ROS 2 params-file sections.

A params file has a shared section ``/**`` (the game and the run, common
knowledge of every node) and one section per node, e.g. ``player_1`` with that
player's learner settings. ``load_params_file`` gives the same ``GameConfig``
that the nodes build from their declared ROS parameters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from ..games.basis import PolynomialBasis
from ..errors import ConfigError
from ..games.game import Game
from ..learning.learner import LearnerGains
from ..games.models import make_model
from .schema import EXCITATION, EXTRAPOLATION, GAME, GAME_PLAYER, IDENTIFIER, LEARNER, PROBING, RUN
from .values import MAX_STEPS, read_numbers, read_section

# Realtime, run.learning_rate unset: the actor weights are exchanged at most this often. Each
# exchange is a timer, a publish and a delivery per player and a bundle to each of them (about
# ten message events), while a player's learning takes every sample at run.time_step whatever
# the exchange rate (core.runs.samples); at 1 kHz, exchanging every tick doubled the graph's
# message events per tick.
DEFAULT_EXCHANGE_HZ = 100.0


def _required(values: dict, key: str, prefix: str, why: str):
    if values[key] is None:
        raise ConfigError(f"{prefix}.{key}", f"is required {why}")
    return values[key]


@dataclass(frozen=True)
class ExtrapolationSpec:
    """Where player i evaluates its Bellman error besides the trajectory (Assumption 1)."""

    kind: str = EXTRAPOLATION.default("kind")
    low: tuple = ()
    high: tuple = ()
    counts: tuple = ()
    num_points: int = 0
    seed: int = EXTRAPOLATION.default("seed")
    points: tuple = ()

    @classmethod
    def from_params(cls, params: dict, state_dim: int, prefix: str) -> "ExtrapolationSpec":
        values = EXTRAPOLATION.read(params, prefix)
        kind = values["kind"]
        if kind == "none":
            return cls()
        if kind == "list":
            points = _required(values, "points", prefix, "for kind list")
            if not points or len(points) % state_dim:
                raise ConfigError(f"{prefix}.points", f"must hold M x {state_dim} values (row-major), got {len(points)}")
            return cls(kind=kind, points=points)
        why = f"for kind {kind}"
        low = read_numbers(_required(values, "low", prefix, why), f"{prefix}.low", state_dim)
        high = read_numbers(_required(values, "high", prefix, why), f"{prefix}.high", state_dim)
        if np.any(np.asarray(high) <= np.asarray(low)):
            raise ConfigError(f"{prefix}.high", f"must exceed {prefix}.low in every coordinate, got {list(high)} vs {list(low)}")
        if kind == "grid":
            counts = _required(values, "counts", prefix, why)
            if len(counts) == 1:
                counts = counts * state_dim
            if len(counts) != state_dim:
                raise ConfigError(f"{prefix}.counts", f"must have 1 or {state_dim} values, got {len(counts)}")
            return cls(kind=kind, low=low, high=high, counts=counts)
        num_points = _required(values, "num_points", prefix, why)
        return cls(kind=kind, low=low, high=high, num_points=num_points, seed=values["seed"])

    def build(self, state_dim: int) -> np.ndarray:
        if self.kind == "none":
            return np.zeros((0, state_dim))
        if self.kind == "list":
            return np.asarray(self.points, dtype=float).reshape(-1, state_dim)
        if self.kind == "grid":
            axes = [np.linspace(lo, hi, c) for lo, hi, c in zip(self.low, self.high, self.counts)]
            return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, state_dim)
        rng = np.random.default_rng(self.seed)
        return rng.uniform(self.low, self.high, size=(self.num_points, state_dim))


@dataclass(frozen=True)
class ProbingSettings:
    """Exploration signal a * sum_k sin(w_k t) added to the applied control for t < duration
    (duration 0: always), as the PE-based baseline of Vamvoudakis & Lewis needs."""

    amplitude: float = PROBING.default("amplitude")
    frequencies: tuple = PROBING.default("frequencies")
    duration: float = PROBING.default("duration")

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "ProbingSettings":
        return cls(**PROBING.read(params, prefix))

    def signal(self, t: float, size: int) -> np.ndarray:
        if self.amplitude == 0.0 or (self.duration > 0.0 and t >= self.duration):
            return np.zeros(size)
        return np.full(size, self.amplitude * float(np.sum(np.sin(np.asarray(self.frequencies) * t))))


@dataclass(frozen=True)
class ExcitationSettings:
    """Finite excitation for the identifier: a seeded sum of sinusoids on this player's input,
    amplitude / sqrt(K) * sum_k sin(w_k s_k t + phi_k), for at most ``duration`` seconds.
    mode on: from t = 0; auto: only while the stack is ill-conditioned (core.learning.identifier); off."""

    mode: str = EXCITATION.default("mode")
    amplitude: float = EXCITATION.default("amplitude")
    frequencies: tuple = EXCITATION.default("frequencies")
    duration: float = EXCITATION.default("duration")
    threshold: float = EXCITATION.default("threshold")  # lambda_min / lambda_max of the stack that counts as identified
    seed: int = EXCITATION.default("seed")

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "ExcitationSettings":
        values = EXCITATION.read(params, prefix)
        if not values["frequencies"]:
            raise ConfigError(f"{prefix}.frequencies", "must be positive numbers, got []")
        return cls(**values)


@dataclass(frozen=True)
class IdentifierSettings:
    """One player's concurrent-learning identifier of f(x) = Y(x) theta (core.learning.identifier)."""

    enabled: bool = IDENTIFIER.default("enabled")
    theta_initial: tuple = ()  # () = zeros
    gain: float = IDENTIFIER.default("gain")  # k_theta; 0 = auto (normalised by the stack's lambda_max)
    step_fraction: float = IDENTIFIER.default("step_fraction")  # auto: h k lambda_max(Gamma S)
    gamma: tuple = ()  # Gamma_theta: () = identity, q values = its diagonal, q*q = the matrix
    instantaneous_gain: float = IDENTIFIER.default("instantaneous_gain")
    stack_size: int = IDENTIFIER.default("stack_size")
    window: int = IDENTIFIER.default("window")  # steps per pair
    pair_form: str = IDENTIFIER.default("pair_form")
    quadrature: str = IDENTIFIER.default("quadrature")  # integral pairs: sum_l Y(x_l) (Euler plant) or the trapezoid rule
    window_stride: int = IDENTIFIER.default("window_stride")  # integral pairs: 0 = window (disjoint)
    stack: str = IDENTIFIER.default("stack")  # select: M pairs kept by lambda_min; accumulate: the sums over every pair
    derivative_window: int = IDENTIFIER.default("derivative_window")  # Savitzky-Golay frame (odd), derivative form
    derivative_order: int = IDENTIFIER.default("derivative_order")
    excitation: ExcitationSettings = field(default_factory=ExcitationSettings)
    # The input gains g_i: identified with f (the unknowns become [theta, theta_g]), from
    # input_gains_initial (() = zeros); off: the given g_i are checked against the data, and a
    # relative mismatch above input_gain_tolerance is warned of (core.learning.identifier).
    identify_inputs: bool = IDENTIFIER.default("identify_inputs")
    input_gains_initial: tuple = ()  # () = zeros
    input_gain_tolerance: float = IDENTIFIER.default("input_gain_tolerance")

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "IdentifierSettings":
        if not isinstance(params, dict):
            raise ConfigError(prefix, f"must be a mapping of identifier settings, got {params!r}")
        values = IDENTIFIER.read(params, prefix)
        frame, order = values["derivative_window"], values["derivative_order"]
        if frame % 2 == 0 or order >= frame:
            raise ConfigError(f"{prefix}.derivative_window", f"must be odd and above derivative_order ({order}), got {frame}")
        excitation = read_section(params, "excitation", f"{prefix}.excitation")
        return cls(**values, excitation=ExcitationSettings.from_params(excitation, f"{prefix}.excitation"))


@dataclass(frozen=True)
class PlayerSettings:
    """One player's learner: gains, initial estimates, extrapolation points, probing."""

    gains: LearnerGains
    gamma_initial: float
    critic_initial: tuple
    actor_initial: tuple
    extrapolation: ExtrapolationSpec
    probing: ProbingSettings = field(default_factory=ProbingSettings)
    identifier: IdentifierSettings = field(default_factory=IdentifierSettings)

    @classmethod
    def from_params(cls, params: dict, basis_size: int, state_dim: int, prefix: str) -> "PlayerSettings":
        values = LEARNER.read(params, prefix)
        gains = LearnerGains(**{key.name: values[key.name] for key in LEARNER.keys if key.live})
        if values["gamma_initial"] > gains.gamma_max:
            raise ConfigError(f"{prefix}.gamma_initial", f"must not exceed gamma_max ({gains.gamma_max}), got {values['gamma_initial']}")
        critic = read_numbers(values["critic_initial"], f"{prefix}.critic_initial", basis_size)
        actor = read_numbers(values["actor_initial"], f"{prefix}.actor_initial", basis_size)
        extrapolation = ExtrapolationSpec.from_params(read_section(params, "extrapolation", f"{prefix}.extrapolation"), state_dim, f"{prefix}.extrapolation")
        probing = ProbingSettings.from_params(read_section(params, "probing", f"{prefix}.probing"), f"{prefix}.probing")
        identifier = IdentifierSettings.from_params(read_section(params, "identifier", f"{prefix}.identifier"), f"{prefix}.identifier")
        return cls(gains, values["gamma_initial"], critic, actor, extrapolation, probing, identifier)


@dataclass(frozen=True)
class RunSettings:
    time_step: float
    duration: float
    integrator: str = RUN.default("integrator")
    mode: str = RUN.default("mode")
    initial_state: tuple = ()
    record_every: int = RUN.default("record_every")
    control_rate: Optional[float] = None  # realtime mode, Hz; None (0 in a file) means 1 / sample_period (1 / time_step)
    learning_rate: Optional[float] = None  # realtime mode, Hz, a divisor of the control rate; None (0): see learning_every
    measurement_noise: float = RUN.default("measurement_noise")  # standard deviation added to the published state
    noise_seed: int = RUN.default("noise_seed")
    state_bound: float = RUN.default("state_bound")  # 0: from the game (core.runs.divergence)
    weight_bound: float = RUN.default("weight_bound")  # 0: from the game
    settle_tolerance: float = RUN.default("settle_tolerance")  # 1/s, see core.learning.settling
    step_check: str = RUN.default("step_check")  # core.runs.step_limit
    sample_period: Optional[float] = None  # s between the plant's (robot's) samples, a multiple of time_step; None (0): time_step

    @classmethod
    def from_params(cls, params: dict, state_dim: int, prefix: str = "run") -> "RunSettings":
        values = RUN.read(params, prefix)
        values["initial_state"] = read_numbers(values["initial_state"], f"{prefix}.initial_state", state_dim)
        for rate in ("control_rate", "learning_rate", "sample_period"):
            values[rate] = values[rate] or None  # 0: the default rate (period)
        settings = cls(**values)
        if settings.sample_period is not None:
            ratio = settings.sample_period / settings.time_step
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ConfigError(f"{prefix}.sample_period", f"must be a whole multiple of {prefix}.time_step "
                                  f"({settings.time_step:g} s; the learning laws sub-step between samples), got {settings.sample_period:g} s")
            if not 1 <= settings.num_samples:
                raise ConfigError(f"{prefix}.duration", f"must hold at least one sample period ({settings.sample_period:g} s), "
                                  f"got {settings.duration:g} s")
            if settings.control_rate is not None and abs(settings.control_rate * settings.sample_period - 1.0) > 1e-6:
                raise ConfigError(f"{prefix}.control_rate", f"{settings.control_rate:g} Hz contradicts {prefix}.sample_period "
                                  f"{settings.sample_period:g} s (a sample per control tick: leave it 0 or set "
                                  f"{1.0 / settings.sample_period:g})")
        if settings.learning_rate is not None:
            ratio = settings.rate / settings.learning_rate
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
                raise ConfigError(f"{prefix}.learning_rate", f"must divide the control rate {settings.rate:g} Hz "
                                  f"(control rate / learning rate a whole number), got {settings.learning_rate:g}")
        steps = settings.duration / settings.time_step
        if not 1 <= round(steps) <= MAX_STEPS:
            raise ConfigError(f"{prefix}.duration", f"must be 1 to {MAX_STEPS:.0e} steps of {prefix}.time_step "
                              f"({settings.time_step:g} s), got {settings.duration:g} s")
        return settings

    @property
    def rate(self) -> float:
        """Realtime control rate in Hz, a sample per tick (run.control_rate, default 1 / run.sample_period,
        which defaults to 1 / run.time_step)."""
        return self.control_rate if self.control_rate is not None else 1.0 / self.period

    @property
    def learning_every(self) -> int:
        """Realtime: control ticks per exchange of the actor weights (1: every tick). Unset: the
        fewest that bring the exchange to DEFAULT_EXCHANGE_HZ or below."""
        if self.learning_rate is None:
            return max(1, math.ceil(self.rate / DEFAULT_EXCHANGE_HZ - 1e-9))
        return int(round(self.rate / self.learning_rate))

    @property
    def exchange_rate(self) -> float:
        """Realtime: Hz of the actor-weights exchange (run.learning_rate, default the control rate
        over ``learning_every``)."""
        return self.rate / self.learning_every

    @property
    def num_steps(self) -> int:
        return int(round(self.duration / self.time_step))

    @property
    def period(self) -> float:
        """Seconds between two samples of the plant or robot (run.sample_period, default run.time_step)."""
        return self.time_step if self.sample_period is None else self.sample_period

    @property
    def substeps(self) -> int:
        """Euler steps of run.time_step the learning laws take per sample (1: a sample every step)."""
        return 1 if self.sample_period is None else int(round(self.sample_period / self.time_step))

    @property
    def control_sample_period(self) -> Optional[float]:
        """Realtime, run.sample_period unset: the period of samples taken at run.control_rate,
        when it is a whole number (2 or more) of time steps; else None. A robot samples at its
        own rate against the wall clock, so this is its sample period (the launcher sets it for
        the simulated robot): a plant's tick advances run.sample_period of simulated time."""
        if self.mode != "realtime" or self.sample_period is not None or self.control_rate is None:
            return None
        steps = 1.0 / (self.control_rate * self.time_step)
        whole = round(steps)
        return whole * self.time_step if whole >= 2 and abs(steps - whole) <= 1e-6 * steps else None

    @property
    def num_samples(self) -> int:
        """Samples of the run (each ``substeps`` learning steps); = num_steps at the default sample period."""
        return self.num_steps if self.sample_period is None else int(round(self.duration / self.sample_period))


@dataclass(frozen=True)
class GameSpec:
    """The common-knowledge game: model, dimensions, costs, bases, known ideal weights."""

    name: str
    model: str
    state_dim: int
    input_dims: tuple
    basis_degrees: tuple
    state_costs: tuple
    input_costs: tuple
    ideal_weights: tuple  # per player: tuple of p floats or None
    raw: dict

    @classmethod
    def from_params(cls, params: dict, prefix: str = "game") -> "GameSpec":
        values = GAME.read(params, prefix)
        state_dim, input_dims = values["state_dim"], values["input_dims"]
        num_players = values["num_players"] or len(input_dims)
        if num_players != len(input_dims):
            raise ConfigError(f"{prefix}.input_dims", f"must have one entry per player ({num_players}), got {len(input_dims)}")
        basis_size = PolynomialBasis(state_dim, values["basis_degrees"]).size
        state_costs, input_costs, ideal = [], [], []
        for i in range(num_players):
            name = f"{prefix}.player_{i + 1}"
            section = params.get(f"player_{i + 1}")
            if not isinstance(section, dict):
                raise ConfigError(name, "is required (Q, R of this player)")
            known = section.get("ideal_weights")
            player = GAME_PLAYER.read({k: v for k, v in section.items() if k != "ideal_weights" or known not in (None, [])}, name)
            q = read_numbers(player["Q"], f"{name}.Q")
            if len(q) != state_dim * state_dim:
                raise ConfigError(f"{name}.Q", f"needs {state_dim}x{state_dim} = {state_dim * state_dim} values (row-major), got {len(q)}")
            state_costs.append(np.reshape(q, (state_dim, state_dim)))
            r = np.asarray(read_numbers(player["R"], f"{name}.R", sum(m * m for m in input_dims)))
            blocks, offset = [], 0
            for m in input_dims:
                blocks.append(r[offset : offset + m * m].reshape(m, m))
                offset += m * m
            input_costs.append(tuple(blocks))
            weights = player["ideal_weights"]
            ideal.append(None if weights is None else read_numbers(weights, f"{name}.ideal_weights", basis_size))
        return cls(
            name=values["name"],
            model=values["model"],
            state_dim=state_dim,
            input_dims=input_dims,
            basis_degrees=values["basis_degrees"],
            state_costs=tuple(state_costs),
            input_costs=tuple(input_costs),
            ideal_weights=tuple(ideal),
            raw=params,
        )

    @property
    def num_players(self) -> int:
        return len(self.input_dims)

    @property
    def basis_size(self) -> int:
        return PolynomialBasis(self.state_dim, self.basis_degrees).size

    def build(self) -> Game:
        model = make_model(self.model, self.raw, self.state_dim, self.input_dims)
        bases = [PolynomialBasis(self.state_dim, self.basis_degrees) for _ in self.input_dims]
        return Game(model, list(self.state_costs), [list(r) for r in self.input_costs], bases, name=self.name)


@dataclass(frozen=True)
class GameConfig:
    game: GameSpec
    run: RunSettings
    players: tuple  # PlayerSettings per player
    source: Optional[str] = None

    @classmethod
    def from_sections(cls, shared: dict, nodes: dict, source: Optional[str] = None, players_required=None) -> "GameConfig":
        """``shared`` is the ``/**`` parameter tree, ``nodes`` maps node names to theirs.

        ``players_required`` (0-based indices, default all) must have a ``learner`` section;
        the settings of any other absent player are None (a player node knows only its own).
        """
        if not isinstance(shared, dict):
            raise ConfigError("/**", f"must be a mapping of parameters, got {shared!r}")
        game = GameSpec.from_params(read_section(shared, "game", "game"))
        run = RunSettings.from_params(read_section(shared, "run", "run"), game.state_dim)
        required = range(game.num_players) if players_required is None else players_required
        players = []
        for i in range(game.num_players):
            node = f"player_{i + 1}"
            tree = nodes.get(node, {})
            if not isinstance(tree, dict):
                raise ConfigError(node, f"must be a mapping of parameters, got {tree!r}")
            section = tree.get("learner")
            if section is not None and not isinstance(section, dict):
                raise ConfigError(f"{node}.learner", f"must be a mapping of settings, got {section!r}")
            if section is None and i not in required:
                players.append(None)
                continue
            if section is None:
                raise ConfigError(f"{node}.learner", "is required (this player's gains and initial weights)")
            players.append(PlayerSettings.from_params(section, game.basis_size, game.state_dim, f"{node}.learner"))
        return cls(game, run, tuple(players), source)

    def without_extrapolation(self, probing: Optional[ProbingSettings] = None) -> "GameConfig":
        """The same game with no extrapolation points (and optionally a probing signal on every
        input): the baseline in the style of Vamvoudakis & Lewis."""
        return replace(
            self,
            players=tuple(
                replace(p, extrapolation=ExtrapolationSpec(), probing=probing or p.probing) for p in self.players
            ),
        )


def read_params_file(path) -> tuple[dict, dict]:
    """Split a ROS 2 params file into the shared ``/**`` tree and the per-node trees."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError("config", f"cannot read {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ConfigError("config", f"{path} is not valid YAML: {exc}") from None
    if not isinstance(document, dict):
        raise ConfigError("config", f"{path} is not a ROS 2 params file (top level must map node names to sections)")
    shared, nodes = {}, {}
    for node_name, section in document.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError("config", f"section {node_name!r} of {path} has no ros__parameters")
        parameters = section["ros__parameters"] or {}
        if node_name in ("/**", "**"):
            shared = parameters
        else:
            # "player_1", "/player_1", "/**/player_1" (any namespace) and "/ns/player_1"
            # all select the node named player_1.
            nodes[str(node_name).rsplit("/", 1)[-1]] = parameters
    return shared, nodes


def load_params_file(path, overrides: Optional[dict] = None) -> GameConfig:
    shared, nodes = read_params_file(path)
    if overrides:
        shared = {**shared, "run": {**shared.get("run", {}), **overrides}}
    return GameConfig.from_sections(shared, nodes, source=str(path))

