"""nash-gap: each player's gain from deviating alone (eps-Nash) for learned or given policies."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..core.config.sections import load_params_file
from ..core.runs.divergence import Divergence, DivergedError
from ..core.errors import ConfigError
from ..core.analysis.best_response import ShootingSettings
from ..core.analysis.nash_gap import policy_game
from ..core.analysis.nash_gap import (
    STATE_SETS, NashGapSettings, check_state_set, evaluation_states, format_table, nash_gap, to_json,
)
from ..core.analysis.references import ideal_weights
from ..core.runs.simulator import Simulator
from ..core.results.summary import write_json

DEFAULT_CONFIG = "config/two_player.yaml"
WEIGHT_SOURCES = ("learned", "initial", "ideal")


def add_arguments(parser) -> None:
    parser.add_argument("--config", help=f"ROS 2 params file (default: the recording's own with a recording "
                                          f"--weights, else {DEFAULT_CONFIG})")
    parser.add_argument(
        "--weights", default="learned", metavar="learned|initial|ideal|FILE_OR_RUN",
        help="actor weights: of a simulate run of the config (default), the config's initial ones, the ideal W*, "
             "or those of a `simulate --json` file or a recording",
    )
    parser.add_argument("--states", default="run", metavar="|".join(STATE_SETS),
                        help="initial states: the run's x(0) (default), a 3-per-axis grid or N seeded samples "
                             "in the extrapolation box")
    parser.add_argument("--tolerance", type=float, default=ShootingSettings().relative_tolerance, metavar="REL",
                        help="refine the shooting grid until eps_i changes by less than REL * J_i (default %(default)g)")
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def silent(message: str) -> None:
    """--quiet: no progress."""


def _is_recording(source: str) -> bool:
    path = Path(source)
    return path.is_dir() or path.suffix == ".mcap"


def _recording_weights(source: str, config):
    from ..recording.bag import BagError
    from ..recording.load import load_recording
    from ..recording.report import summary

    try:
        rec = load_recording(source)
        config = config or rec.config()
    except (BagError, OSError) as exc:
        raise ConfigError("--weights", f"cannot read the recording {source}: {exc}") from None
    if rec.diverged is not None:
        raise DivergedError(rec.diverged)  # its last weights are no policy
    game = config.game.build()
    players = summary(rec, config, game)["players"]
    return config, [p["actor_weights"] for p in players], [p.get("input_gains_hat") for p in players]


def _json_weights(source: str):
    try:
        document = json.loads(Path(source).read_text())
        weights = [p["actor_weights"] for p in document["players"]]
        gains = [p.get("input_gains_hat") for p in document["players"]]
        diverged = document.get("diverged")
    except OSError as exc:
        raise ConfigError("--weights", f"cannot read {source}: {exc.strerror}") from None
    except (ValueError, KeyError, TypeError):
        raise ConfigError("--weights", f"{source} is not a `simulate --json` file (players[].actor_weights)") from None
    if diverged:
        raise DivergedError(Divergence.from_dict(diverged))  # the run of that file: its weights are no policy
    return weights, gains


def load_weights(source: str, config_path, say=progress):
    """(config, game, actor weights (N, p)) for a --weights value. Where the players identified
    their input gains, the game's g_j are their estimates (core.analysis.nash_gap.policy_game):
    the policies are those they applied."""
    config = None
    gains = None
    if source not in WEIGHT_SOURCES and _is_recording(source):
        config, weights, gains = _recording_weights(source, load_params_file(config_path) if config_path else None)
    else:
        config = load_params_file(config_path or DEFAULT_CONFIG)
    game = config.game.build()
    if source == "learned":
        say(f"simulating {config.run.duration:g} s of {config.game.name} for the learned weights")
        simulator = Simulator(config)
        trajectory = simulator.run()
        if trajectory.diverged is not None:
            raise DivergedError(trajectory.diverged)  # no policy to measure
        weights = trajectory.final_learner.actor
        game = simulator.player_game  # with identify_inputs: the g_hat_j the policies used
    elif source == "initial":
        weights = [p.actor_initial for p in config.players]
    elif source == "ideal":
        weights = ideal_weights(config.game, game)
        if any(w is None for w in weights):
            raise ConfigError("--weights", "the ideal weights of this game are unknown (give them in the config or use learned)")
    elif not _is_recording(source):
        if not Path(source).is_file():
            raise ConfigError("--weights", f"must be learned, initial, ideal, a `simulate --json` file or a recording, got {source!r}")
        weights, gains = _json_weights(source)
    if gains is not None and any(g is not None for g in gains):
        game = policy_game(game, gains)
        say("the policies use the players' identified input gains g_hat_j")
    return config, game, checked_weights(weights, game)


def checked_weights(weights, game) -> np.ndarray:
    try:
        weights = np.array(weights, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("--weights", "the players' actor weights differ in length") from None
    if weights.shape != (game.num_players, game.basis_size) or not np.all(np.isfinite(weights)):
        raise ConfigError("--weights", f"needs {game.num_players} x {game.basis_size} finite actor weights for this game, got {weights.tolist()}")
    return weights


def box_of(config):
    """low, high of the first player's extrapolation box (grid or random), else (None, None)."""
    for player in config.players:
        if player is not None and player.extrapolation.kind in ("grid", "random"):
            return player.extrapolation.low, player.extrapolation.high
    return None, None


# report's quick look: a coarser shooting grid and tolerance (the table states the tolerance reached).
QUICK = NashGapSettings(shooting=ShootingSettings(relative_tolerance=1e-3, step_times_rate=1.0))


def gap_of(config, game, weights, states: str = "run", settings: NashGapSettings = NashGapSettings(), say=progress):
    """The nash gap of the weights from the config's state set, with progress on stderr."""
    points = evaluation_states(states, config.run.initial_state, *box_of(config))
    return nash_gap(game, weights, points, settings, progress=say)


def run(args) -> int:
    say = silent if args.quiet else progress
    check_state_set(args.states)  # before a simulation for the learned weights
    if not args.tolerance > 0:
        raise ConfigError("--tolerance", f"must be positive, got {args.tolerance}")
    config, game, weights = load_weights(args.weights, args.config, say)
    settings = NashGapSettings(shooting=ShootingSettings(relative_tolerance=args.tolerance))
    gap = gap_of(config, game, weights, args.states, settings, say)
    print(format_table(gap))
    if args.json:
        write_json(to_json(gap), args.json)
    return 0
