"""The parameter schema: every key of a params file stated once, with its type, default, bounds
and one line of meaning.

The config dataclasses (``core.config.sections``) take their defaults from here and read their
keys with ``Section.read``; the nodes declare their ROS parameters from here (``graph.params``:
types, descriptions, ranges, which gains may change at run time); the tables of
``docs/configuration.md`` are ``docs_table`` of each section. What involves two keys (the
learning rate divides the control rate, ``gamma_initial`` <= ``gamma_max``, ``high`` > ``low``)
is checked by the dataclass that holds both, once.

Kinds: ``number`` (a finite real), ``numbers`` (a flat list of them), ``integer``, ``integers``,
``flag`` (true or false), ``text``, ``choice`` (one of ``choices``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from ..learning.settling import SETTLE_TOLERANCE
from .values import (
    INT_LIMIT, MAX_DEGREE, MAX_INPUT_DIM, MAX_PLAYERS, MAX_POINTS, MAX_STATE_DIM, read_choice, read_flag,
    read_integer, read_integers, read_number, read_numbers, read_text,
)
from ..errors import ConfigError

__all__ = ["Key", "Section", "REQUIRED", "SECTIONS", "docs_table", "find_key", "section_of", "with_tables"]

KINDS = ("number", "numbers", "integer", "integers", "flag", "text", "choice")
REQUIRED = "required"  # the default of a key a params file must set

INTEGRATORS = ("euler", "rk4")
MODES = ("lockstep", "realtime")
EXTRAPOLATION_KINDS = ("grid", "random", "list", "none")
PAIR_FORMS = ("integral", "derivative")
STEP_CHECKS = ("refuse", "warn", "off")  # core.runs.step_limit
QUADRATURES = ("rectangle", "trapezoid")
STACK_MODES = ("select", "accumulate")
EXCITATION_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class Key:
    """One key: ``default`` is REQUIRED, None (optional, nothing where absent) or the value."""

    name: str
    kind: str
    meaning: str
    default: object = REQUIRED
    low: Optional[float] = None  # bounds of the value (of every value of a list), inclusive unless open
    high: Optional[float] = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple = ()
    shown: str = ""  # the docs' default column, where the value alone does not say it
    live: bool = False  # a running node takes a new value (set_parameters)

    def __post_init__(self):
        assert self.kind in KINDS and (self.kind == "choice") == bool(self.choices), self

    def read(self, value, name: str):
        """``value`` checked and typed (float, int, bool, str, tuples for lists)."""
        if self.kind == "number":
            return read_number(value, name, self.low, self.high, self.open_low, self.open_high)
        if self.kind == "numbers":
            return read_numbers(value, name, None, self.low, self.high, self.open_low, self.open_high)
        if self.kind == "integer":
            return read_integer(value, name, -INT_LIMIT - 1 if self.low is None else int(self.low), int(self.high or INT_LIMIT))
        if self.kind == "integers":
            return read_integers(value, name, int(1 if self.low is None else self.low), int(self.high or INT_LIMIT))
        if self.kind == "flag":
            return read_flag(value, name)
        if self.kind == "choice":
            return read_choice(value, name, self.choices)
        return read_text(value, name)


@dataclass(frozen=True)
class Section:
    """The keys of one mapping of a params file; ``path`` is where it stands (``player_j`` for
    each player j, ``learner`` in the section ``/**/player_i`` of a player's node)."""

    path: str
    keys: tuple

    def __getitem__(self, name: str) -> Key:
        for key in self.keys:
            if key.name == name:
                return key
        raise KeyError(f"{self.path}.{name}")

    def default(self, name: str):
        """The default of a key with one (dataclass fields take theirs from here)."""
        value = self[name].default
        assert value not in (REQUIRED, None), (self.path, name)
        return value

    def read(self, params: dict, prefix: str) -> dict:
        """Every key's value: read where ``params`` sets it, else its default (None for an
        optional key); ConfigError naming ``prefix.key`` for a value of the wrong type or out of
        bounds, or a required key absent."""
        values = {}
        for key in self.keys:
            name = f"{prefix}.{key.name}"
            if key.name in params:
                values[key.name] = key.read(params[key.name], name)
            elif key.default == REQUIRED:
                raise ConfigError(name, "is required")
            else:
                values[key.name] = key.default
        return values


def _gain(name, meaning, positive) -> Key:
    return Key(name, "number", meaning, low=0.0, open_low=positive, live=True)


GAME = Section("game", (
    Key("name", "text", "the game's name; the header.frame_id of every message", "game"),
    Key("model", "text", "the plant: vamvoudakis_lewis_2011, linear, or module.path:factory (a user model; the "
        "factory is called with the game section)"),
    Key("num_players", "integer", "number of players N, equal to the length of input_dims", None, 1, MAX_PLAYERS,
        shown="the length of `input_dims`"),
    Key("state_dim", "integer", "state dimension n; must match the model", REQUIRED, 1, MAX_STATE_DIM),
    Key("input_dims", "integers", "input dimension m_i of each player, one per player; must match the model",
        REQUIRED, 1, MAX_INPUT_DIM),
    Key("basis_degrees", "integers", "the polynomial basis σ holds all monomials of these degrees "
        "([x1², x1x2, x2²] for the example)", (2,), 1, MAX_DEGREE),
    Key("A", "numbers", "model linear: the drift matrix A, n × n row-major", None, shown="—"),
))

GAME_PLAYER = Section("game.player_j", (
    Key("Q", "numbers", "player j's state cost Q_j, n × n row-major, symmetric positive semidefinite"),
    Key("R", "numbers", "player j's input costs R_j1 … R_jN concatenated, each m_k × m_k row-major; symmetric, "
        "R_jj positive definite"),
    Key("B", "numbers", "model linear: player j's input matrix B_j, n × m_j row-major", None, shown="—"),
    Key("ideal_weights", "numbers", "known ideal weights W_j* (p values), for the error columns; computed where a "
        "reference exists (the example's exact V_j*, the coupled-Riccati solution of an LQ game)", None, shown="none"),
))

RUN = Section("run", (
    Key("time_step", "number", "the control step h in seconds (simulated time per step)", REQUIRED, 0.0, open_low=True),
    Key("duration", "number", "simulated seconds, 1 … 10¹⁰ steps of time_step", REQUIRED, 0.0, open_low=True),
    Key("integrator", "choice", "euler (what the graph does) or rk4 (simulate only: classical RK4 of the joint "
        "ODE, a reference)", "euler", choices=INTEGRATORS),
    Key("mode", "choice", "lockstep (deterministic, waits for every player) or realtime (timers at a control rate)",
        "lockstep", choices=MODES),
    Key("initial_state", "numbers", "the initial state x(0), n values"),
    Key("record_every", "integer", "diagnostics every this many steps, and at the last", 1, 1, INT_LIMIT),
    Key("control_rate", "number", "realtime: the timer rate in Hz, a sample per tick; with sample_period set it must "
        "be 1 / sample_period (or 0)", 0.0, 0.0, shown="0 (= 1 / `sample_period`)"),
    Key("learning_rate", "number", "realtime: Hz of the actor-weights exchange (the learning takes every sample at "
        "time_step at any rate); control_rate / learning_rate must be a whole number ≥ 1", 0.0, 0.0,
        shown="0 (= `control_rate` / k, the smallest whole k that gives 100 Hz or less)"),
    Key("measurement_noise", "number", "standard deviation of the noise the plant adds to every state it "
        "publishes (and simulate to what its players see)", 0.0, 0.0),
    Key("noise_seed", "integer", "seed of the measurement noise", 0, 0, INT_LIMIT),
    Key("state_bound", "number", "|x|∞ beyond which the run has diverged", 0.0, 0.0,
        shown="0 (= 100 × max(\\|x(0)\\|∞, every extrapolation box))"),
    Key("weight_bound", "number", "|Ŵ_c|∞, |Ŵ_a|∞ beyond which the run has diverged", 0.0, 0.0,
        shown="0 (= 10⁶ × max(1, \\|Ŵ_c(0)\\|, \\|Ŵ_a(0)\\|, \\|W*\\| given))"),
    Key("settle_tolerance", "number", "1/s: a player has settled when max(|dŴ_c/dt|, |dŴ_a/dt|) over the last "
        "tenth of the run stays below this × max(1, |Ŵ_c|∞)", SETTLE_TOLERANCE, 0.0, open_low=True),
    Key("step_check", "choice", "what a learning step above the largest stable Euler step estimated at start gets "
        "(refused beyond 1.5 × the estimate, warned above it)", "refuse", choices=STEP_CHECKS),
    Key("sample_period", "number", "seconds between the plant's (robot's) samples, a whole multiple of time_step: "
        "the controls are held and the learning laws take sample_period / time_step steps at each sample; "
        "record_every then counts samples", 0.0, 0.0, shown="0 (= `time_step`)"),
))

LEARNER = Section("learner", (
    _gain("eta_c1", "critic gain on the trajectory Bellman error", True),
    _gain("eta_c2", "critic gain on the extrapolated Bellman errors", False),
    _gain("eta_a1", "actor gain towards the critic", True),
    _gain("eta_a2", "actor damping", False),
    _gain("beta", "forgetting factor of the least-squares gain", False),
    _gain("nu", "normalisation ρ = 1 + ν ωᵀΓω", True),
    _gain("gamma_max", "saturation bound of ‖Γ‖", True),
    Key("gamma_initial", "number", "Γ(0) = gamma_initial I; at most gamma_max", REQUIRED, 0.0, open_low=True),
    Key("critic_initial", "numbers", "the initial critic weights Ŵ_c(0), p values"),
    Key("actor_initial", "numbers", "the initial actor weights Ŵ_a(0), p values"),
))

EXTRAPOLATION = Section("learner.extrapolation", (
    Key("kind", "choice", "where the Bellman error is also evaluated (Assumption 1): a grid, random points, a "
        "list, or none", "none", choices=EXTRAPOLATION_KINDS),
    Key("low", "numbers", "grid, random: the box's lower corner, n values", None, shown="required for grid, random"),
    Key("high", "numbers", "grid, random: the box's upper corner, n values, above low in every coordinate", None,
        shown="required for grid, random"),
    Key("counts", "integers", "grid: points per axis, 1 or n values", None, 1, MAX_POINTS, shown="required for grid"),
    Key("num_points", "integer", "random: the number of points", None, 1, MAX_POINTS, shown="required for random"),
    Key("seed", "integer", "random: the seed of the points", 0, 0, INT_LIMIT),
    Key("points", "numbers", "list: M × n values, row-major", None, shown="required for list"),
))

PROBING = Section("learner.probing", (
    Key("amplitude", "number", "a in a Σ_k sin(w_k t) added to the applied control (the baseline's exploration)",
        0.0, 0.0),
    Key("frequencies", "numbers", "w_k in rad/s", (1.0,)),
    Key("duration", "number", "seconds of probing from the start, 0 for always; read by simulate only (a node "
        "probes for the whole run)", 0.0, 0.0, shown="0 (always)"),
))

IDENTIFIER = Section("learner.identifier", (
    Key("enabled", "flag", "identify the drift f(x) = Y(x)θ online instead of using the true f", False),
    Key("theta_initial", "numbers", "the initial estimate θ̂(0), q values", (), shown="zeros"),
    Key("gain", "number", "k_θ of the identifier law; 0 uses the stack's own least-squares gain", 0.0, 0.0,
        shown="0 (auto)"),
    Key("step_fraction", "number", "auto gain: h k_θ λ_max(Γ_θ S), below 2 (explicit Euler is unstable beyond)",
        0.5, 0.0, 2.0, open_low=True, open_high=True),
    Key("gamma", "numbers", "Γ_θ: q values (its diagonal) or q × q row-major", (), shown="identity"),
    Key("instantaneous_gain", "number", "weight of the newest pair beside the stack (0: off)", 0.0, 0.0),
    Key("stack_size", "integer", "the history stack size M_θ", 30, 1, MAX_POINTS),
    Key("window", "integer", "learning steps (run.time_step) a recorded pair spans; samples longer than a step "
        "(run.sample_period): the nearest whole number of samples, at least one", 50, 1, MAX_POINTS),
    Key("pair_form", "choice", "integral (derivative-free) or derivative (a Savitzky–Golay ẋ)", "integral",
        choices=PAIR_FORMS),
    Key("quadrature", "choice", "integral pairs: rectangle (exact for the graph's Euler plant) or trapezoid (a "
        "continuous-time plant: a robot, a simulator)", "rectangle", choices=QUADRATURES),
    Key("window_stride", "integer", "integral pairs: a new pair every this many learning steps (sliding windows; "
        "samples as for window); 0: window (disjoint windows)", 0, 0, MAX_POINTS),
    Key("stack", "choice", "select (stack_size pairs kept by λ_min) or accumulate (the least-squares sums over "
        "every pair)", "select", choices=STACK_MODES),
    Key("derivative_window", "integer", "derivative form: the Savitzky–Golay frame, odd and above "
        "derivative_order", 11, 1, MAX_POINTS),
    Key("derivative_order", "integer", "derivative form: the Savitzky–Golay polynomial order", 3, 1, MAX_POINTS),
    Key("identify_inputs", "flag", "identify the input gains g_i with f (the unknowns become θ and θ_g); off: the "
        "given g_i are checked against the data and a mismatch is warned of", False),
    Key("input_gains_initial", "numbers", "the initial estimate θ̂_g(0) of the input gains (a rough guess of every "
        "B_i, or of the g_i basis' weights)", (), shown="zeros"),
    Key("input_gain_tolerance", "number", "given g_i: the relative mismatch with the data that is warned of", 0.1,
        0.0, open_low=True),
))

EXCITATION = Section("learner.identifier.excitation", (
    Key("mode", "choice", "finite excitation of this player's input: auto (while the stack is ill-conditioned), "
        "on (from the start) or off", "auto", choices=EXCITATION_MODES),
    Key("amplitude", "number", "the excitation's amplitude", 1.0, 0.0),
    Key("frequencies", "numbers", "the excitation's base frequencies in rad/s", (1.0, 2.3, 4.1, 6.7, 9.3),
        0.0, open_low=True),
    Key("duration", "number", "seconds: the longest excitation from the start", 2.0, 0.0),
    Key("threshold", "number", "the stack's λ_min / λ_max that counts as identified", 1e-4, 0.0, 1.0,
        open_low=True, open_high=True),
    Key("seed", "integer", "the seed of the excitation's frequencies and phases", 0, 0, INT_LIMIT),
))

SECTIONS = (GAME, GAME_PLAYER, RUN, LEARNER, EXTRAPOLATION, PROBING, IDENTIFIER, EXCITATION)


def section_of(path: str) -> Optional[Section]:
    """The section at a dotted path (``game.player_2`` is ``game.player_j``), or None."""
    parts = path.split(".")
    if len(parts) >= 2 and parts[0] == "game" and parts[1].startswith("player_") and parts[1][7:].isdigit():
        parts[1] = "player_j"
    path = ".".join(parts)
    return next((section for section in SECTIONS if section.path == path), None)


def find_key(path: str) -> Optional[Key]:
    """The key at a dotted path (``run.initial_state``, ``learner.identifier.window``,
    ``game.player_1.Q``), or None if the schema has none there."""
    parent, _, name = path.rpartition(".")
    section = section_of(parent)
    if section is None:
        return None
    return next((key for key in section.keys if key.name == name), None)


_SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def _number_text(value) -> str:
    """1000000 as 10⁶, the rest as %g."""
    if value >= 1e5 and math.log10(value).is_integer():
        return "10" + str(int(math.log10(value))).translate(_SUPERSCRIPTS)
    return f"{value:g}"


def _bounds_text(key: Key) -> str:
    low, high = key.low, key.high
    if key.kind in ("integer", "integers"):
        low = 1 if low is None and key.kind == "integers" else low
        if high is None or high == INT_LIMIT:
            return f"≥ {_number_text(low)}" if low is not None else ""
        return f"{_number_text(low)} … {_number_text(high)}"
    if low is not None and high is not None:
        return (f"in {'(' if key.open_low else '['}{_number_text(low)}, "
                f"{_number_text(high)}{')' if key.open_high else ']'}")
    if low is not None:
        return f"{'>' if key.open_low else '≥'} {_number_text(low)}"
    if high is not None:
        return f"{'<' if key.open_high else '≤'} {_number_text(high)}"
    return ""


def _accepts(key: Key) -> str:
    what = {"integer": "integer", "integers": "integers", "flag": "true or false"}.get(key.kind, "")
    if key.kind == "choice" and not all(choice in key.meaning for choice in key.choices):
        what = "one of " + ", ".join(f"`{c}`" for c in key.choices)
    bounds = _bounds_text(key)
    prefix = " ".join(part for part in (what, bounds) if part)
    return f"{prefix}: {key.meaning}" if prefix else key.meaning


def _shown_default(key: Key) -> str:
    if key.shown:
        return key.shown
    if key.default == REQUIRED:
        return "required"
    if isinstance(key.default, bool):
        return str(key.default).lower()
    if isinstance(key.default, str):
        return f"`{key.default}`"
    if isinstance(key.default, tuple):
        return "`[" + ", ".join(f"{v:g}" if isinstance(v, int) else repr(v) for v in key.default) + "]`"
    return f"{key.default:g}"


def docs_table(section: Section) -> str:
    """The Markdown table of a section's keys, as docs/configuration.md shows it."""
    lines = ["| key | default | accepts |", "|---|---|---|"]
    for key in section.keys:
        accepts = _accepts(key).replace("|", "\\|")
        lines.append(f"| `{key.name}` | {_shown_default(key)} | {accepts} |")
    return "\n".join(lines)


TABLE_MARKER = "<!-- schema table: {} -->"


def with_tables(text: str) -> str:
    """A page with the table after each ``<!-- schema table: PATH -->`` line made anew from the
    schema (docs/configuration.md; its test checks the committed page equals this)."""
    out, lines, i = [], text.split("\n"), 0
    markers = {TABLE_MARKER.format(section.path): section for section in SECTIONS}
    while i < len(lines):
        out.append(lines[i])
        section = markers.get(lines[i].strip())
        i += 1
        if section is not None:
            while i < len(lines) and lines[i].startswith("|"):
                i += 1
            out.extend(docs_table(section).split("\n"))
    return "\n".join(out)
