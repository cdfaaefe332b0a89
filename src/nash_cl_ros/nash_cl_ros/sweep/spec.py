"""What a sweep varies, and the runs it makes: one validated ``GameConfig`` per run.

A parameter is named by its place in the params file:

* ``run.KEY`` (``run.time_step``, ``run.initial_state``, ``run.duration``, ...), the shared run section;
* ``learner.KEY`` for every player at once, ``player_N.learner.KEY`` for one player; nested
  settings with dots (``learner.extrapolation.seed``, ``learner.probing.amplitude``).

The runs are the product of the ``--set`` lists, the ``--samples`` draws of the ``--sample``
ranges (all sampled parameters drawn together), the seeds and the initial states. Each run's
config is the params file with those values written in, parsed by ``GameConfig.from_sections``
exactly as ``simulate`` parses it (each value read once, by the schema's reader of its key), so a
run is what ``simulate`` would do with that file; a key the schema does not have is refused.
"""
from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import yaml

from ..core.config.schema import find_key
from ..core.config.sections import GameConfig, read_params_file
from ..core.errors import ConfigError

SAMPLE_SCALES = ("log", "lin")


@dataclass(frozen=True)
class Sampled:
    """A range to draw from: uniform in log(value) (``log``) or in value (``lin``)."""

    scale: str
    low: float
    high: float

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        if self.scale == "log":
            return np.exp(rng.uniform(math.log(self.low), math.log(self.high), count))
        return rng.uniform(self.low, self.high, count)


@dataclass
class SweepSpec:
    """The parameters of a sweep (``--set``, ``--sample``, ``--seeds``, ``--initial-states``)."""

    config: str
    values: dict = field(default_factory=dict)  # key -> list of values
    sampled: dict = field(default_factory=dict)  # key -> Sampled
    samples: int = 10
    sample_seed: int = 0
    seeds: int = 0  # 0: the file's seeds only; K: seed offsets 0..K-1
    initial_states: object = None  # None, "random:K[:LOW:HIGH]" or a list of states


def _split_values(text: str, option: str, key: str) -> list[str]:
    """``1,2,[0.5, 1]`` -> ['1', '2', '[0.5, 1]'] (commas inside brackets kept)."""
    parts, depth, current = [], 0, ""
    for char in text:
        if char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
        if char == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += char
    parts.append(current)
    parts = [p.strip() for p in parts]
    if depth != 0 or any(not p for p in parts):
        raise ConfigError(option, f"{key}: expected comma-separated values, got {text!r}")
    return parts


def _check_key(key: str, option: str) -> None:
    parts = key.split(".")
    valid = (len(parts) >= 2 and parts[0] in ("run", "learner")) or (
        len(parts) >= 3 and parts[0].startswith("player_") and parts[0][7:].isdigit() and parts[1] == "learner")
    if not valid or any(not p for p in parts):
        raise ConfigError(option, f"{key!r} is not a sweepable parameter: name it run.KEY, learner.KEY (every player) "
                                  "or player_N.learner.KEY (one player)")
    if find_key(key.split(".", 1)[1] if parts[0].startswith("player_") else key) is None:
        raise ConfigError(option, f"{key!r}: no such parameter (the keys are in docs/configuration.md)")


def parse_set(text: str, option: str = "--set") -> tuple[str, list]:
    """``learner.eta_a1=0.5,1,2`` -> ('learner.eta_a1', [0.5, 1, 2])."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not values.strip():
        raise ConfigError(option, f"expected KEY=V1,V2,..., got {text!r}")
    _check_key(key, option)
    parsed = []
    for value in _split_values(values, option, key):
        try:
            parsed.append(yaml.safe_load(value))
        except yaml.YAMLError:
            raise ConfigError(option, f"{key}: cannot read the value {value!r}") from None
    return key, parsed


def parse_sample(text: str, option: str = "--sample") -> tuple[str, Sampled]:
    """``learner.beta=log:0.1:10`` -> ('learner.beta', Sampled('log', 0.1, 10))."""
    key, sep, spec = text.partition("=")
    key = key.strip()
    if not sep:
        raise ConfigError(option, f"expected KEY=log:LOW:HIGH or KEY=lin:LOW:HIGH, got {text!r}")
    _check_key(key, option)
    parts = spec.split(":")
    if len(parts) != 3 or parts[0] not in SAMPLE_SCALES:
        raise ConfigError(option, f"{key}: expected log:LOW:HIGH or lin:LOW:HIGH, got {spec!r}")
    try:
        low, high = float(parts[1]), float(parts[2])
    except ValueError:
        raise ConfigError(option, f"{key}: LOW and HIGH must be numbers, got {spec!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ConfigError(option, f"{key}: needs finite LOW < HIGH, got {spec!r}")
    if parts[0] == "log" and low <= 0:
        raise ConfigError(option, f"{key}: a log range needs LOW > 0, got {spec!r}")
    return key, Sampled(parts[0], low, high)


def parse_initial_states(text: str, state_dim: int, option: str = "--initial-states"):
    """``random:K``, ``random:K:LOW:HIGH`` or ``x1,x2;x1,x2;...`` -> the spec (checked)."""
    if text.startswith("random:"):
        parts = text.split(":")
        try:
            count = int(parts[1])
            box = tuple(float(v) for v in parts[2:])
        except (ValueError, IndexError):
            raise ConfigError(option, f"expected random:K or random:K:LOW:HIGH, got {text!r}") from None
        if count < 1 or len(box) not in (0, 2) or (box and not box[0] < box[1]):
            raise ConfigError(option, f"expected random:K (K >= 1) or random:K:LOW:HIGH with LOW < HIGH, got {text!r}")
        return ("random", count, box)
    states = []
    for chunk in text.split(";"):
        try:
            state = [float(v) for v in chunk.strip().strip("[]").split(",")]
        except ValueError:
            raise ConfigError(option, f"expected states x1,...,xn separated by ';', got {chunk!r}") from None
        if len(state) != state_dim or not all(math.isfinite(v) for v in state):
            raise ConfigError(option, f"each state needs {state_dim} finite values, got {chunk!r}")
        states.append(tuple(state))
    return ("list", states)


def _assign(tree: dict, path: list[str], value, key: str) -> None:
    node = tree
    for part in path[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif not isinstance(child, dict):
            raise ConfigError(key, f"{part} is not a section of settings in the params file")
        node = child
    node[path[-1]] = value


@dataclass
class Run:
    """One run: its number, the values it sets (key -> value) and its validated config."""

    index: int
    values: dict
    config: GameConfig


def _box(base: GameConfig) -> tuple[np.ndarray, np.ndarray]:
    """The players' extrapolation boxes together (the region the learner is asked to know),
    else +-|x(0)|_inf in every coordinate."""
    boxes = [(p.extrapolation.low, p.extrapolation.high) for p in base.players if p.extrapolation.low]
    if boxes:
        return np.min([low for low, _ in boxes], axis=0), np.max([high for _, high in boxes], axis=0)
    initial_state = base.run.initial_state
    scale = max(float(np.max(np.abs(initial_state))), 1e-3)
    return -scale * np.ones(len(initial_state)), scale * np.ones(len(initial_state))


def expand(spec: SweepSpec) -> list[Run]:
    """The runs of ``spec``, each with its config parsed and validated (errors name the option)."""
    shared, nodes = read_params_file(spec.config)
    base = GameConfig.from_sections(shared, nodes, source=str(spec.config))
    N, n = base.game.num_players, base.game.state_dim
    if not isinstance(spec.samples, int) or spec.samples < 1:
        raise ConfigError("--samples", f"must be a positive integer, got {spec.samples!r}")
    if spec.seeds < 0:
        raise ConfigError("--seeds", f"must be a non-negative integer, got {spec.seeds}")
    for key in list(spec.values) + list(spec.sampled):
        if key.startswith("player_") and not 1 <= int(key.split(".")[0][7:]) <= N:
            raise ConfigError(key, f"the game has players 1..{N}")
    axes = [[(key, v) for v in values] for key, values in spec.values.items()]
    if spec.sampled:
        rng = np.random.default_rng(spec.sample_seed)
        draws = {key: sampled.draw(rng, spec.samples) for key, sampled in spec.sampled.items()}
        axes.append([tuple((key, float(draws[key][s])) for key in spec.sampled) for s in range(spec.samples)])
    if spec.seeds:
        axes.append([("seed", s) for s in range(spec.seeds)])
    if spec.initial_states is not None:
        kind = spec.initial_states[0]
        if kind == "random":
            count, box = spec.initial_states[1], spec.initial_states[2]
            low, high = (np.full(n, box[0]), np.full(n, box[1])) if box else _box(base)
            states = np.random.default_rng(spec.sample_seed + 1).uniform(low, high, size=(count, n))
        else:
            states = np.asarray(spec.initial_states[1], float)
        axes.append([("run.initial_state", [float(v) for v in state]) for state in states])
    runs = []
    for index, combination in enumerate(itertools.product(*axes) if axes else [()]):
        values = {}
        for item in combination:
            for key, value in (item if isinstance(item[0], tuple) else (item,)):
                values[key] = value
        runs.append(Run(index, values, _config_of(shared, nodes, values, N, spec.config)))
    return runs


def _config_of(shared, nodes, values, num_players, source) -> GameConfig:
    run_section = dict(shared.get("run") or {})
    node_trees = {}
    for key, value in values.items():
        if key == "seed":
            continue
        parts = key.split(".")
        if parts[0] == "run":
            _assign(run_section, parts[1:], value, key)
            continue
        players = range(num_players) if parts[0] == "learner" else [int(parts[0][7:]) - 1]
        path = parts[1:] if parts[0] == "learner" else parts[2:]
        for i in players:
            name = f"player_{i + 1}"
            if name not in node_trees:
                node_trees[name] = copy.deepcopy(nodes.get(name) or {})
            node_trees[name].setdefault("learner", {})
            _assign(node_trees[name]["learner"], path, value, key)
    seed = values.get("seed", 0)
    if seed:
        run_section["noise_seed"] = int(run_section.get("noise_seed", 0)) + seed
        for i in range(num_players):
            name = f"player_{i + 1}"
            if name not in node_trees:
                node_trees[name] = copy.deepcopy(nodes.get(name) or {})
            learner = node_trees[name].setdefault("learner", {})
            for section in (learner.get("extrapolation"), (learner.get("identifier") or {}).get("excitation")):
                if isinstance(section, dict):
                    section["seed"] = int(section.get("seed", 0)) + seed
    try:
        return GameConfig.from_sections({**shared, "run": run_section}, {**nodes, **node_trees}, source=str(source))
    except ConfigError as exc:
        described = ", ".join(f"{k}={_short(v)}" for k, v in values.items())
        raise ConfigError(exc.parameter, f"{exc.problem} (in the run with {described})") from None


def _short(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
