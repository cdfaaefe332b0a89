"""relearn RUN --player I: feed a recording back through player I's learner.

The player's learner is rebuilt from the params file stored in the recording; each
recorded State k and ActorWeightsBundle k (in step order) makes one learning update, whose
result is compared with the recorded LearningDiagnostics k+1 and ActorWeights k+1 of that
player. A lockstep recording reproduces them exactly (the exit status says whether it
did): the check that a recording is complete and the learner deterministic.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ..recording.load import Recording, load_recording
from ..recording.bag import BagError
from ..core.runs.agents import PlayerAgent
from ..core.runs.divergence import Divergence, DivergedError
from ..core.results.summary import write_json


def add_arguments(parser) -> None:
    parser.add_argument("run", help="recording: a bag directory or its .mcap file")
    parser.add_argument("--player", type=int, required=True, metavar="I", help="player number, 1..N")
    parser.add_argument("--json", metavar="FILE", help="write the comparison as JSON")


def difference(got, recorded) -> float:
    """max |got - recorded|; inf where the two differ in shape or either holds a non-finite
    value (a NaN must not read as a match: Python's max(0.0, nan) is 0.0)."""
    got, recorded = np.asarray(got, dtype=float), np.asarray(recorded, dtype=float)
    if got.shape != recorded.shape:
        return math.inf
    if got.size == 0:
        return 0.0
    gap = np.abs(got - recorded)
    return float(gap.max()) if np.all(np.isfinite(gap)) else math.inf


def _step(agent: PlayerAgent, state, bundle, h: float):
    """The player node's learning step of sample k (observed): one update at one step a sample,
    else the sample's run.sample_period / run.time_step Euler steps with the bundle held."""
    if agent.substeps == 1:
        return agent.update(state, bundle, h)
    return agent.learn(bundle).diagnostics


def relearn(rec: Recording, player: int) -> dict:
    """Replay the recorded inputs of ``player`` (1-based); returns the comparison."""
    config = rec.config(players_required=[player - 1])
    if not 1 <= player <= config.game.num_players:
        raise BagError(f"--player must be 1..{config.game.num_players} for this recording, got {player}")
    agent = PlayerAgent(config, player - 1)
    diagnostics = rec.diagnostics.get(player, {})
    weights = rec.actor_weights.get(player, {})
    if not (0 in rec.states and 0 in rec.bundles) and diagnostics:
        # The recording starts later (recorder started late, or the player was restarted):
        # begin from the first recorded learning state.
        first = min(diagnostics)
        d = diagnostics[first]
        agent.restore(first, d["critic"], d["gamma"], d["actor"], d["theta_hat"])
    start = agent.step
    worst = {"critic": 0.0, "actor": 0.0, "gamma": 0.0, "theta_hat": 0.0}  # NaN-proof: see difference()
    compared = {"diagnostics": 0, "actor_weights": 0}
    first_difference = None  # (step, field)

    def compare(step: int, field: str, key: str, got, recorded) -> None:
        nonlocal first_difference
        gap = difference(got, recorded)
        worst[key] = max(worst[key], gap)
        if gap != 0.0 and first_difference is None:
            first_difference = (step, field)

    h = config.run.time_step
    # Learning updates stop where the recording does, and at the last learning state recorded
    # (the graph also publishes the final State and Bundle of step num_steps, not learned from).
    last = max(max(diagnostics, default=0), max(weights, default=0))
    while agent.step < last and agent.step in rec.states and agent.step in rec.bundles:
        k = agent.step
        # What the node does with State k: the identifier's data of step k - 1, then the update.
        agent.observe(k, rec.states[k][1], rec.applied_controls.get(k, ()), rec.states[k][0])
        result = _step(agent, rec.states[k][1], rec.bundles[k], h)
        recorded = diagnostics.get(k + 1)
        if recorded is not None:
            compared["diagnostics"] += 1
            compare(k + 1, "diagnostics.critic_weights", "critic", result.critic_weights, recorded["critic"])
            compare(k + 1, "diagnostics.actor_weights", "actor", result.actor_weights, recorded["actor"])
            compare(k + 1, "diagnostics.gamma", "gamma", result.gamma.ravel(), recorded["gamma"])
            if result.identifier is not None:
                compare(k + 1, "diagnostics.theta_hat", "theta_hat", result.identifier.theta, recorded["theta_hat"])
        if k + 1 in weights:
            compared["actor_weights"] += 1
            compare(k + 1, "actor_weights.actor_weights", "actor", result.actor_weights, weights[k + 1])
    # A recorded run that diverged: the step after the last recorded learning state is where the
    # player saw it; the same update must leave the same bound.
    diverged = None
    if rec.diverged is not None and agent.step in rec.states and agent.step in rec.bundles:
        k = agent.step
        agent.observe(k, rec.states[k][1], rec.applied_controls.get(k, ()), rec.states[k][0])
        try:
            _step(agent, rec.states[k][1], rec.bundles[k], h)
        except DivergedError as exc:
            diverged = exc.divergence
    return {
        "diverged": None if diverged is None else diverged.as_dict(),
        "recorded_diverged": None if rec.diverged is None else rec.diverged.as_dict(),
        "player": player, "first_step": start, "last_step": agent.step, "steps": agent.step - start,
        "compared": compared, "max_abs_difference": worst,
        "first_difference": None if first_difference is None else {"step": first_difference[0], "field": first_difference[1]},
        "exact": first_difference is None and compared["diagnostics"] > 0,
        "mode": rec.mode or config.run.mode,
        "identifies": agent.identifier is not None,
    }


def run(args) -> int:
    rec = load_recording(args.run)
    if rec.warning:
        print(f"warning: {rec.warning}", file=sys.stderr)
    result = relearn(rec, args.player)
    if args.json:
        write_json(result, args.json)
    worst = result["max_abs_difference"]
    print(f"relearn player {result['player']} on {args.run}: {result['steps']} learning updates "
          f"(steps {result['first_step']}..{result['last_step']}, {result['mode']} run), compared with "
          f"{result['compared']['diagnostics']} recorded diagnostics and {result['compared']['actor_weights']} actor weights")
    for key in ("critic", "actor", "gamma") + (("theta_hat",) if result["identifies"] else ()):
        print(f"  max |{key:6} - recorded| = {worst[key]:.3e}")
    if result["compared"]["diagnostics"] == 0:
        print("  nothing to compare: the recording has no state/bundle/diagnostics sequence for this player")
        return 1
    if result["recorded_diverged"] is not None:  # an outcome, whether reproduced or not
        recorded = Divergence.from_dict(result["recorded_diverged"])
        again = result["diverged"]
        print("  reproduced exactly up to the divergence" if result["exact"] else "  differs before the divergence")
        print(f"relearn: DIVERGED (the recorded run): {recorded.line()}"
              + (f"; player {result['player']}'s update there leaves its bound too ({again['what']})" if again else ""),
              file=sys.stderr)
        return 1
    if result["exact"]:
        print("  reproduced exactly")
        return 0
    if result["first_difference"] is not None:
        where = result["first_difference"]
        print(f"  first difference at step {where['step']}: {where['field']} of player {result['player']}")
    if result["mode"] == "lockstep":
        print("  NOT reproduced: a lockstep recording must match exactly (incomplete or inconsistent recording)")
        return 1
    print("  differs (expected for a realtime run: players may have used other bundles than the recorded ones)")
    return 0
