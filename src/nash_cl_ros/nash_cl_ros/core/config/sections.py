"""Typed configuration, parsed and validated once from ROS 2 params-file sections.

A params file has a shared section ``/**`` (the game and the run, common
knowledge of every node) and one section per node, e.g. ``player_1`` with that
player's learner settings. ``load_params_file`` gives the same ``GameConfig``
that the nodes build from their declared ROS parameters.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from ..games.basis import PolynomialBasis
from ..errors import ConfigError
from ..games.game import Game
from ..learning.learner import LearnerGains
from ..games.models import make_model, matrix_param
from .values import (
    MAX_DEGREE, MAX_INPUT_DIM, MAX_PLAYERS, MAX_POINTS, MAX_STATE_DIM, MAX_STEPS, read_choice, read_count,
    read_flag, read_integer, read_integers, read_number, read_section, read_value, read_vector,
)
from ..learning.settling import SETTLE_TOLERANCE

INTEGRATORS = ("euler", "rk4")
MODES = ("lockstep", "realtime")
EXTRAPOLATION_KINDS = ("grid", "random", "list", "none")
PAIR_FORMS = ("integral", "derivative")
STEP_CHECKS = ("refuse", "warn", "off")  # core.runs.step_limit
QUADRATURES = ("rectangle", "trapezoid")
STACK_MODES = ("select", "accumulate")
EXCITATION_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class ExtrapolationSpec:
    """Where player i evaluates its Bellman error besides the trajectory (Assumption 1)."""

    kind: str = "none"
    low: tuple = ()
    high: tuple = ()
    counts: tuple = ()
    num_points: int = 0
    seed: int = 0
    points: tuple = ()

    @classmethod
    def from_params(cls, params: dict, state_dim: int, prefix: str) -> "ExtrapolationSpec":
        kind = read_choice(params, "kind", f"{prefix}.kind", EXTRAPOLATION_KINDS, "none")
        if kind == "none":
            return cls()
        if kind == "list":
            points = read_vector(params, "points", f"{prefix}.points", required=True)
            if points.size == 0 or points.size % state_dim:
                raise ConfigError(f"{prefix}.points", f"must hold M x {state_dim} values (row-major), got {points.size}")
            return cls(kind=kind, points=tuple(points))
        low = read_vector(params, "low", f"{prefix}.low", length=state_dim, required=True)
        high = read_vector(params, "high", f"{prefix}.high", length=state_dim, required=True)
        if np.any(high <= low):
            raise ConfigError(f"{prefix}.high", f"must exceed {prefix}.low in every coordinate, got {high.tolist()} vs {low.tolist()}")
        if kind == "grid":
            counts = read_integers(params, "counts", f"{prefix}.counts", required=True, high=MAX_POINTS)
            if len(counts) == 1:
                counts = counts * state_dim
            if len(counts) != state_dim:
                raise ConfigError(f"{prefix}.counts", f"must have 1 or {state_dim} values, got {len(counts)}")
            return cls(kind=kind, low=tuple(low), high=tuple(high), counts=counts)
        num_points = read_integers(params, "num_points", f"{prefix}.num_points", required=True, high=MAX_POINTS)[0]
        seed = read_integer(params, "seed", f"{prefix}.seed", default=0)
        return cls(kind=kind, low=tuple(low), high=tuple(high), num_points=num_points, seed=seed)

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

    amplitude: float = 0.0
    frequencies: tuple = (1.0,)
    duration: float = 0.0

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "ProbingSettings":
        amplitude = read_number(params, "amplitude", f"{prefix}.amplitude", default=0.0, nonnegative=True)
        frequencies = read_vector(params, "frequencies", f"{prefix}.frequencies", default=[1.0])
        duration = read_number(params, "duration", f"{prefix}.duration", default=0.0, nonnegative=True)
        return cls(amplitude, tuple(frequencies), duration)

    def signal(self, t: float, size: int) -> np.ndarray:
        if self.amplitude == 0.0 or (self.duration > 0.0 and t >= self.duration):
            return np.zeros(size)
        return np.full(size, self.amplitude * float(np.sum(np.sin(np.asarray(self.frequencies) * t))))


@dataclass(frozen=True)
class ExcitationSettings:
    """Finite excitation for the identifier: a seeded sum of sinusoids on this player's input,
    amplitude / sqrt(K) * sum_k sin(w_k s_k t + phi_k), for at most ``duration`` seconds.
    mode on: from t = 0; auto: only while the stack is ill-conditioned (core.learning.identifier); off."""

    mode: str = "auto"
    amplitude: float = 1.0
    frequencies: tuple = (1.0, 2.3, 4.1, 6.7, 9.3)
    duration: float = 2.0
    threshold: float = 1e-4  # lambda_min / lambda_max of the stack that counts as identified
    seed: int = 0

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "ExcitationSettings":
        frequencies = read_vector(params, "frequencies", f"{prefix}.frequencies", default=list(cls.frequencies))
        if frequencies.size == 0 or np.any(frequencies <= 0):
            raise ConfigError(f"{prefix}.frequencies", f"must be positive numbers, got {frequencies.tolist()}")
        threshold = read_number(params, "threshold", f"{prefix}.threshold", default=cls.threshold, positive=True)
        if threshold >= 1.0:
            raise ConfigError(f"{prefix}.threshold", f"must be below 1 (a ratio lambda_min / lambda_max), got {threshold}")
        return cls(
            mode=read_choice(params, "mode", f"{prefix}.mode", EXCITATION_MODES, cls.mode),
            amplitude=read_number(params, "amplitude", f"{prefix}.amplitude", default=cls.amplitude, nonnegative=True),
            frequencies=tuple(frequencies),
            duration=read_number(params, "duration", f"{prefix}.duration", default=cls.duration, nonnegative=True),
            threshold=threshold,
            seed=read_integer(params, "seed", f"{prefix}.seed", default=0),
        )


@dataclass(frozen=True)
class IdentifierSettings:
    """One player's concurrent-learning identifier of f(x) = Y(x) theta (core.learning.identifier)."""

    enabled: bool = False
    theta_initial: tuple = ()  # () = zeros
    gain: float = 0.0  # k_theta; 0 = auto (normalised by the stack's lambda_max)
    step_fraction: float = 0.5  # auto: h k lambda_max(Gamma S)
    gamma: tuple = ()  # Gamma_theta: () = identity, q values = its diagonal, q*q = the matrix
    instantaneous_gain: float = 0.0
    stack_size: int = 30
    window: int = 50  # steps per pair
    pair_form: str = "integral"
    quadrature: str = "rectangle"  # integral pairs: sum_l Y(x_l) (Euler plant) or the trapezoid rule (continuous time)
    window_stride: int = 0  # integral pairs: a new pair every this many steps (sliding windows); 0 = window (disjoint)
    stack: str = "select"  # select: M pairs kept by lambda_min; accumulate: the sums over every pair (least squares)
    derivative_window: int = 11  # Savitzky-Golay frame (odd), derivative form
    derivative_order: int = 3
    excitation: ExcitationSettings = field(default_factory=ExcitationSettings)
    # The input gains g_i: identified with f (the unknowns become [theta, theta_g]), from
    # input_gains_initial (() = zeros); off: the given g_i are checked against the data, and a
    # relative mismatch above input_gain_tolerance is warned of (core.learning.identifier).
    identify_inputs: bool = False
    input_gains_initial: tuple = ()
    input_gain_tolerance: float = 0.1

    @classmethod
    def from_params(cls, params: dict, prefix: str) -> "IdentifierSettings":
        if not isinstance(params, dict):
            raise ConfigError(prefix, f"must be a mapping of identifier settings, got {params!r}")
        step_fraction = read_number(params, "step_fraction", f"{prefix}.step_fraction", default=cls.step_fraction, positive=True)
        if step_fraction >= 2.0:
            raise ConfigError(f"{prefix}.step_fraction", f"must be below 2 (explicit Euler is unstable beyond), got {step_fraction}")
        form = read_choice(params, "pair_form", f"{prefix}.pair_form", PAIR_FORMS, cls.pair_form)
        frame = read_count(params, "derivative_window", f"{prefix}.derivative_window", cls.derivative_window)
        order = read_integer(params, "derivative_order", f"{prefix}.derivative_order", default=cls.derivative_order, high=MAX_POINTS)
        if frame % 2 == 0 or order >= frame or order < 1:
            raise ConfigError(f"{prefix}.derivative_window", f"must be odd and above derivative_order ({order} >= 1), got {frame}")
        excitation = read_section(params, "excitation", f"{prefix}.excitation")
        return cls(
            enabled=read_flag(params, "enabled", f"{prefix}.enabled", False),
            theta_initial=tuple(read_vector(params, "theta_initial", f"{prefix}.theta_initial", default=[])),
            gain=read_number(params, "gain", f"{prefix}.gain", default=0.0, nonnegative=True),
            step_fraction=step_fraction,
            gamma=tuple(read_vector(params, "gamma", f"{prefix}.gamma", default=[])),
            instantaneous_gain=read_number(params, "instantaneous_gain", f"{prefix}.instantaneous_gain", default=0.0, nonnegative=True),
            stack_size=read_count(params, "stack_size", f"{prefix}.stack_size", cls.stack_size),
            window=read_count(params, "window", f"{prefix}.window", cls.window),
            pair_form=form,
            quadrature=read_choice(params, "quadrature", f"{prefix}.quadrature", QUADRATURES, cls.quadrature),
            window_stride=read_integer(params, "window_stride", f"{prefix}.window_stride", default=0, high=MAX_POINTS),
            stack=read_choice(params, "stack", f"{prefix}.stack", STACK_MODES, cls.stack),
            derivative_window=frame,
            derivative_order=order,
            excitation=ExcitationSettings.from_params(excitation, f"{prefix}.excitation"),
            identify_inputs=read_flag(params, "identify_inputs", f"{prefix}.identify_inputs", False),
            input_gains_initial=tuple(read_vector(params, "input_gains_initial", f"{prefix}.input_gains_initial", default=[])),
            input_gain_tolerance=read_number(params, "input_gain_tolerance", f"{prefix}.input_gain_tolerance",
                                             default=cls.input_gain_tolerance, positive=True),
        )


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
        gains = LearnerGains(
            eta_c1=read_number(params, "eta_c1", f"{prefix}.eta_c1", required=True, positive=True),
            eta_c2=read_number(params, "eta_c2", f"{prefix}.eta_c2", required=True, nonnegative=True),
            eta_a1=read_number(params, "eta_a1", f"{prefix}.eta_a1", required=True, positive=True),
            eta_a2=read_number(params, "eta_a2", f"{prefix}.eta_a2", required=True, nonnegative=True),
            beta=read_number(params, "beta", f"{prefix}.beta", required=True, nonnegative=True),
            nu=read_number(params, "nu", f"{prefix}.nu", required=True, positive=True),
            gamma_max=read_number(params, "gamma_max", f"{prefix}.gamma_max", required=True, positive=True),
        )
        gamma_initial = read_number(params, "gamma_initial", f"{prefix}.gamma_initial", required=True, positive=True)
        if gamma_initial > gains.gamma_max:
            raise ConfigError(f"{prefix}.gamma_initial", f"must not exceed gamma_max ({gains.gamma_max}), got {gamma_initial}")
        critic = read_vector(params, "critic_initial", f"{prefix}.critic_initial", length=basis_size, required=True)
        actor = read_vector(params, "actor_initial", f"{prefix}.actor_initial", length=basis_size, required=True)
        extrapolation = ExtrapolationSpec.from_params(read_section(params, "extrapolation", f"{prefix}.extrapolation"), state_dim, f"{prefix}.extrapolation")
        probing = ProbingSettings.from_params(read_section(params, "probing", f"{prefix}.probing"), f"{prefix}.probing")
        identifier = IdentifierSettings.from_params(read_section(params, "identifier", f"{prefix}.identifier"), f"{prefix}.identifier")
        return cls(gains, gamma_initial, tuple(critic), tuple(actor), extrapolation, probing, identifier)


@dataclass(frozen=True)
class RunSettings:
    time_step: float
    duration: float
    integrator: str
    mode: str
    initial_state: tuple
    record_every: int = 1
    control_rate: Optional[float] = None  # realtime mode, Hz; None means 1 / time_step
    learning_rate: Optional[float] = None  # realtime mode, Hz, a divisor of the control rate; None: the control rate
    measurement_noise: float = 0.0  # standard deviation added to the published state
    noise_seed: int = 0
    state_bound: float = 0.0  # |x|_inf beyond which the run has diverged; 0: from the game (core.runs.divergence)
    weight_bound: float = 0.0  # |W_c|, |W_a| beyond which the run has diverged; 0: from the game
    settle_tolerance: float = SETTLE_TOLERANCE  # 1/s, see core.learning.settling
    step_check: str = "refuse"  # a learning step above the estimated stable one (core.runs.step_limit): refuse, warn, off

    @classmethod
    def from_params(cls, params: dict, state_dim: int, prefix: str = "run") -> "RunSettings":
        rate = params.get("control_rate")
        learning = params.get("learning_rate")
        settings = cls(
            time_step=read_number(params, "time_step", f"{prefix}.time_step", required=True, positive=True),
            duration=read_number(params, "duration", f"{prefix}.duration", required=True, positive=True),
            integrator=read_choice(params, "integrator", f"{prefix}.integrator", INTEGRATORS, "euler"),
            mode=read_choice(params, "mode", f"{prefix}.mode", MODES, "lockstep"),
            initial_state=tuple(read_vector(params, "initial_state", f"{prefix}.initial_state", length=state_dim, required=True)),
            record_every=read_integers(params, "record_every", f"{prefix}.record_every", default=1)[0],
            control_rate=None if rate in (None, 0, 0.0) else read_number(params, "control_rate", f"{prefix}.control_rate", positive=True),
            measurement_noise=read_number(params, "measurement_noise", f"{prefix}.measurement_noise", default=0.0, nonnegative=True),
            noise_seed=read_integer(params, "noise_seed", f"{prefix}.noise_seed", default=0),
            learning_rate=None if learning in (None, 0, 0.0) else read_number(params, "learning_rate", f"{prefix}.learning_rate", positive=True),
            state_bound=read_number(params, "state_bound", f"{prefix}.state_bound", default=0.0, nonnegative=True),
            weight_bound=read_number(params, "weight_bound", f"{prefix}.weight_bound", default=0.0, nonnegative=True),
            settle_tolerance=read_number(params, "settle_tolerance", f"{prefix}.settle_tolerance", default=SETTLE_TOLERANCE, positive=True),
            step_check=read_choice(params, "step_check", f"{prefix}.step_check", STEP_CHECKS, "refuse"),
        )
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
        """Realtime control rate in Hz (run.control_rate, default 1 / run.time_step)."""
        return self.control_rate if self.control_rate is not None else 1.0 / self.time_step

    @property
    def learning_every(self) -> int:
        """Realtime: control ticks per learning update and weights exchange (1: every tick)."""
        return 1 if self.learning_rate is None else int(round(self.rate / self.learning_rate))

    @property
    def num_steps(self) -> int:
        return int(round(self.duration / self.time_step))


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
        model = str(read_value(params, "model", f"{prefix}.model", required=True))
        state_dim = read_integers(params, "state_dim", f"{prefix}.state_dim", required=True, high=MAX_STATE_DIM)[0]
        input_dims = read_integers(params, "input_dims", f"{prefix}.input_dims", required=True, high=MAX_INPUT_DIM)
        num_players = read_integers(params, "num_players", f"{prefix}.num_players", default=len(input_dims), high=MAX_PLAYERS)[0]
        if num_players != len(input_dims):
            raise ConfigError(f"{prefix}.input_dims", f"must have one entry per player ({num_players}), got {len(input_dims)}")
        degrees = read_integers(params, "basis_degrees", f"{prefix}.basis_degrees", default=(2,), high=MAX_DEGREE)
        basis_size = PolynomialBasis(state_dim, degrees).size
        state_costs, input_costs, ideal = [], [], []
        for i in range(num_players):
            name = f"{prefix}.player_{i + 1}"
            section = params.get(f"player_{i + 1}")
            if not isinstance(section, dict):
                raise ConfigError(name, "is required (Q, R of this player)")
            state_costs.append(matrix_param(section, "Q", f"{name}.Q", state_dim, state_dim))
            r = read_vector(section, "R", f"{name}.R", length=sum(m * m for m in input_dims), required=True)
            blocks, offset = [], 0
            for m in input_dims:
                blocks.append(r[offset : offset + m * m].reshape(m, m))
                offset += m * m
            input_costs.append(tuple(blocks))
            known = section.get("ideal_weights")
            ideal.append(None if known in (None, []) else tuple(read_vector(section, "ideal_weights", f"{name}.ideal_weights", length=basis_size)))
        return cls(
            name=str(params.get("name", "game")),
            model=model,
            state_dim=state_dim,
            input_dims=input_dims,
            basis_degrees=degrees,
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

