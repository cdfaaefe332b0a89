"""Reading one typed, checked value out of a ROS 2 params tree: the helpers every section of
``core.config.sections`` is built with. Each names the parameter in its ConfigError and refuses what a
params file can hold but the game cannot take (a string for a number, NaN, a nested list, an
integer beyond what a ROS parameter holds)."""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = [
    "INT_LIMIT", "MAX_DEGREE", "MAX_INPUT_DIM", "MAX_PLAYERS", "MAX_POINTS", "MAX_STATE_DIM", "MAX_STEPS",
    "as_integer", "read_choice", "read_count", "read_flag", "read_integer", "read_integers", "read_number",
    "read_section", "read_value", "read_vector",
]


def read_value(params: dict, key: str, name: str, default=None, required=False):
    if key in params:
        return params[key]
    if required:
        raise ConfigError(name, "is required")
    return default


def read_number(params, key, name, default=None, required=False, positive=False, nonnegative=False) -> float:
    value = read_value(params, key, name, default, required)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, f"must be a number, got {value!r}") from None
    if not np.isfinite(value):
        raise ConfigError(name, f"must be finite, got {value}")
    if positive and value <= 0:
        raise ConfigError(name, f"must be positive, got {value}")
    if nonnegative and value < 0:
        raise ConfigError(name, f"must be non-negative, got {value}")
    return value


def read_vector(params, key, name, length=None, default=None, required=False) -> np.ndarray:
    value = read_value(params, key, name, default, required)
    try:
        array = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ConfigError(name, f"must be a list of numbers, got {value!r}") from None
    if length is not None and array.size != length:
        raise ConfigError(name, f"must have {length} values, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(name, f"has non-finite values: {array.tolist()}")
    return array


# Upper bounds of the structural integers: beyond them a file is a typo (or an attack), and
# building what it asks for would exhaust memory before any error could be reported.
INT_LIMIT = 2 ** 63 - 1  # what a ROS integer parameter holds
MAX_STATE_DIM = 1000
MAX_PLAYERS = 64
MAX_INPUT_DIM = 1000
MAX_DEGREE = 20
MAX_POINTS = 1_000_000  # extrapolation points, history stack entries
MAX_STEPS = 10 ** 10


def as_integer(value, name, low, high, what):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(name, f"must be {what}, got {value!r}")
    if isinstance(value, (float, np.floating)) and (not np.isfinite(value) or value != int(value)):
        raise ConfigError(name, f"must be {what}, got {value!r}")
    value = int(value)
    if value < low:
        raise ConfigError(name, f"must be {what}, got {value}" if low == 1 else f"must be in {low}..{high}, got {value}")
    if value > high:
        raise ConfigError(name, f"must be in {low}..{high}, got {value}")
    return value


def read_integers(params, key, name, default=None, required=False, high=INT_LIMIT) -> tuple[int, ...]:
    """One positive integer or a flat, non-empty list of them."""
    value = read_value(params, key, name, default, required)
    values = list(value) if isinstance(value, (list, tuple)) else [value]
    if not values or any(isinstance(v, (list, tuple, dict)) for v in values):
        raise ConfigError(name, f"must be positive integers, got {value!r}")
    return tuple(as_integer(v, name, 1, high, "a positive integer" if len(values) == 1 else "positive integers")
                 for v in values)


def read_integer(params, key, name, default=None, required=False, low=0, high=INT_LIMIT) -> int:
    """One integer in low..high (a seed, an order)."""
    return as_integer(read_value(params, key, name, default, required), name, low, high, "an integer")


def read_section(params, key, name) -> dict:
    """A nested mapping of the params tree; {} where absent."""
    value = params.get(key)
    if value is None and key not in params:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(name, f"must be a mapping of settings, got {value!r}")
    return value


def read_flag(params, key, name, default=False) -> bool:
    value = read_value(params, key, name, default)
    if not isinstance(value, bool):
        raise ConfigError(name, f"must be true or false, got {value!r}")
    return value


def read_count(params, key, name, default, high=MAX_POINTS) -> int:
    return as_integer(read_value(params, key, name, default), name, 1, high, "a positive integer")


def read_choice(params, key, name, choices, default) -> str:
    value = str(read_value(params, key, name, default))
    if value not in choices:
        raise ConfigError(name, f"must be one of {', '.join(choices)}, got {value!r}")
    return value
