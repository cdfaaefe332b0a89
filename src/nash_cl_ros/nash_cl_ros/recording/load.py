"""A recorded run decoded into per-step arrays (for relearn and report); no rclpy needed.

Topics are matched by their last name component (``/nash_cl/state`` -> ``state``), so a
recording of a graph in any namespace reads the same. A cut-off recording gives what it
holds, with ``warning`` saying what was lost.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import yaml

from .bag import BagError, BagReader, Decoder


def _array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)


@dataclass
class Recording:
    path: str
    run_info: dict  # MCAP metadata "nash_cl" (params text, version, start time, ...)
    warning: Optional[str]
    complete: bool
    message_count: int
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None
    states: dict = field(default_factory=dict)  # step -> (t, x)
    applied_controls: dict = field(default_factory=dict)  # step -> inputs applied over step - 1 (State.applied_controls)
    bundles: dict = field(default_factory=dict)  # step -> (N, p) array (source_steps, present kept aside)
    bundle_sources: dict = field(default_factory=dict)  # step -> source_steps
    controls: dict = field(default_factory=dict)  # player (1-based) -> {step: u}
    actor_weights: dict = field(default_factory=dict)  # player -> {step: W_a}
    diagnostics: dict = field(default_factory=dict)  # player -> {step: dict of arrays/floats}
    status: list = field(default_factory=list)  # decoded GameStatus, in order

    @property
    def params_text(self) -> str:
        return self.run_info.get("params", "")

    def config(self, players_required=()):
        """The GameConfig of the run, from the params file stored in the recording."""
        from ..core.config.sections import GameConfig, read_params_file

        if not self.params_text:
            raise BagError(f"{self.path} holds no params file (MCAP metadata 'nash_cl'), so its game is unknown")
        handle, name = tempfile.mkstemp(suffix=".yaml", prefix="nash_cl_params_")
        try:
            with os.fdopen(handle, "w") as out:
                out.write(self.params_text)
            shared, nodes = read_params_file(name)
        finally:
            os.unlink(name)
        overrides = yaml.safe_load(self.run_info.get("run_overrides") or "{}") or {}
        if overrides:  # the launcher's --duration, --mode, ... on top of the params file
            shared = {**shared, "run": {**shared.get("run", {}), **overrides}}
        return GameConfig.from_sections(shared, nodes, source=self.run_info.get("params_file") or None,
                                        players_required=players_required)

    @property
    def diverged(self):
        """The core.runs.divergence.Divergence that ended the recorded run (the coordinator's last
        "diverged" status), or None."""
        from ..core.runs.divergence import Divergence

        for status in reversed(self.status):
            entries = getattr(status, "diverged", None) or ()  # absent in recordings before the field
            if status.state == "diverged" and len(entries):
                d = entries[0]
                return Divergence(d.time, f"{d.node}: {d.what}", d.value, d.bound)
        return None

    @property
    def mode(self) -> str:
        for status in self.status:
            if status.mode:
                return str(status.mode)
        return ""


def load_recording(path) -> Recording:
    reader = BagReader(path)
    decoder = Decoder(reader)
    rec = Recording(str(path), {}, None, False, 0)
    for message in reader.messages():
        kind = message.topic.rstrip("/").rsplit("/", 1)[-1]
        rec.first_ns = message.log_time if rec.first_ns is None else min(rec.first_ns, message.log_time)
        rec.last_ns = message.log_time if rec.last_ns is None else max(rec.last_ns, message.log_time)
        if kind not in ("state", "actor_weights_bundle", "control", "actor_weights", "diagnostics", "status"):
            continue
        msg = decoder.decode(message)
        if kind == "state":
            rec.states[int(msg.step)] = (float(msg.time), _array(msg.x))
            rec.applied_controls[int(msg.step)] = _array(msg.applied_controls)
        elif kind == "actor_weights_bundle":
            rec.bundles[int(msg.step)] = _array(msg.actor_weights).reshape(int(msg.num_players), int(msg.basis_size))
            rec.bundle_sources[int(msg.step)] = [int(s) for s in msg.source_steps]
        elif kind == "control":
            rec.controls.setdefault(int(msg.player), {})[int(msg.step)] = _array(msg.u)
        elif kind == "actor_weights":
            rec.actor_weights.setdefault(int(msg.player), {})[int(msg.step)] = _array(msg.actor_weights)
        elif kind == "diagnostics":
            rec.diagnostics.setdefault(int(msg.player), {})[int(msg.step)] = {
                "critic": _array(msg.critic_weights),
                "actor": _array(msg.actor_weights),
                "gamma": _array(msg.gamma),
                "bellman_error": float(msg.bellman_error),
                "bellman_error_extrapolation_rms": float(msg.bellman_error_extrapolation_rms),
                "cx": float(msg.cx),
                "rank": int(msg.rank),
                "gamma_norm": float(msg.gamma_norm),
                "late_steps": int(msg.late_steps),
                "lost_messages": int(msg.lost_messages),
                "theta_hat": _array(msg.theta_hat),
                "identifier_lambda_min": float(msg.identifier_lambda_min),
                "identifier_rank": int(msg.identifier_rank),
                "identifier_excitation_active": bool(msg.identifier_excitation_active),
                "identifier_identified": bool(msg.identifier_identified),
                "input_gains_hat": _array(getattr(msg, "input_gains_hat", [])),  # absent before the field
                "input_gains_identified": bool(getattr(msg, "input_gains_identified", False)),
                "final": bool(getattr(msg, "final", False)),  # absent in recordings before the field
            }
        else:
            rec.status.append(msg)
    rec.run_info = dict(reader.metadata.get("nash_cl", {}))
    rec.warning = reader.result.warning
    rec.complete = reader.result.complete
    rec.message_count = reader.result.messages
    return rec
