"""Reading one typed, checked value: the readers every key of ``core.config.schema`` is read
with, and the robot bridge's settings too. Each names the parameter in its ConfigError and
refuses what a params file can hold but the game cannot take: a string or a bool where a
number belongs (``"1.5"``, ``true``), NaN, a nested list, a fraction for a count, an integer
beyond what a ROS parameter holds. An integral decimal (``3.0``) is taken as the integer 3, as
rclpy's own parameter overrides may hand it over."""
from __future__ import annotations

import numbers as _numbers

import numpy as np

from ..errors import ConfigError

__all__ = [
    "INT_LIMIT", "MAX_DEGREE", "MAX_INPUT_DIM", "MAX_PLAYERS", "MAX_POINTS", "MAX_STATE_DIM", "MAX_STEPS",
    "bounds_problem", "read_choice", "read_flag", "read_integer", "read_integers", "read_number", "read_numbers",
    "read_section", "read_text",
]

# Upper bounds of the structural integers: beyond them a file is a typo (or an attack), and
# building what it asks for would exhaust memory before any error could be reported.
INT_LIMIT = 2 ** 63 - 1  # what a ROS integer parameter holds
MAX_STATE_DIM = 1000
MAX_PLAYERS = 64
MAX_INPUT_DIM = 1000
MAX_DEGREE = 20
MAX_POINTS = 1_000_000  # extrapolation points, history stack entries
MAX_STEPS = 10 ** 10


def _is_number(value) -> bool:
    return isinstance(value, _numbers.Real) and not isinstance(value, (bool, np.bool_))


def _as_list(value) -> list:
    """A sequence as a list (rclpy hands arrays over as array.array), a scalar as [scalar]."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if hasattr(value, "tolist") and not _is_number(value):
        return list(value.tolist()) if np.ndim(value) else [value.tolist()]
    return [value]


def bounds_problem(value: float, low=None, high=None, open_low=False, open_high=False):
    """What is wrong with ``value`` against the bounds (inclusive unless open), or None."""
    if low is not None and (value < low or (open_low and value == low)):
        if low == 0:
            return "must be positive" if open_low else "must be non-negative"
        return f"must be {'above' if open_low else 'at least'} {low:g}"
    if high is not None and (value > high or (open_high and value == high)):
        return f"must be {'below' if open_high else 'at most'} {high:g}"
    return None


def read_number(value, name, low=None, high=None, open_low=False, open_high=False) -> float:
    """A finite real number within the bounds."""
    if not _is_number(value):
        raise ConfigError(name, f"must be a finite number, got {value!r}")
    value = _float(value)
    if not np.isfinite(value):
        raise ConfigError(name, f"must be finite, got {value}")
    problem = bounds_problem(value, low, high, open_low, open_high)
    if problem:
        raise ConfigError(name, f"{problem}, got {value}")
    return value


def read_numbers(value, name, length=None, low=None, high=None, open_low=False, open_high=False) -> tuple[float, ...]:
    """A flat list of finite numbers (one number counts as a list of one), each within the bounds."""
    values = _as_list(value)
    if not all(_is_number(v) for v in values):
        raise ConfigError(name, f"must be a flat list of numbers, got {value!r}")
    values = [_float(v) for v in values]
    if length is not None and len(values) != length:
        raise ConfigError(name, f"must have {length} values, got {len(values)}")
    if not all(np.isfinite(values)):
        raise ConfigError(name, f"has non-finite values: {values}")
    for v in values:
        problem = bounds_problem(v, low, high, open_low, open_high)
        if problem:
            raise ConfigError(name, f"{problem.replace('must be', 'must all be')}, got {values}")
    return tuple(values)


def _float(value) -> float:
    try:
        return float(value)
    except OverflowError:  # an integer beyond any double
        return float("inf")


def _integer(value, name, low, high, what) -> int:
    integral = isinstance(value, _numbers.Integral) or (_is_number(value) and _float(value).is_integer())
    if not _is_number(value) or not integral:
        raise ConfigError(name, f"must be {what}, got {value!r}")
    value = int(value)
    if value < low:
        raise ConfigError(name, f"must be {what}, got {value}" if low == 1 else f"must be in {low}..{high}, got {value}")
    if value > high:
        raise ConfigError(name, f"must be in {low}..{high}, got {value}")
    return value


def read_integer(value, name, low=0, high=INT_LIMIT) -> int:
    """One integer in low..high (a count, a seed, an order); 3.0 is 3, 2.5 is refused."""
    return _integer(value, name, low, high, "a positive integer" if low == 1 else "an integer")


def read_integers(value, name, low=1, high=INT_LIMIT) -> tuple[int, ...]:
    """A flat, non-empty list of integers in low..high (one integer counts as a list of one)."""
    values = _as_list(value)
    if not values or not all(_is_number(v) for v in values):
        raise ConfigError(name, f"must be {'positive ' if low == 1 else ''}integers, got {value!r}")
    what = ("a positive integer" if len(values) == 1 else "positive integers") if low == 1 else "integers"
    return tuple(_integer(v, name, low, high, what) for v in values)


def read_flag(value, name) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(name, f"must be true or false, got {value!r}")
    return bool(value)


def read_text(value, name, nonempty=False) -> str:
    if not isinstance(value, str) or (nonempty and not value.strip()):
        raise ConfigError(name, f"must be a {'non-empty ' if nonempty else ''}string, got {value!r}")
    return value.strip() if nonempty else value


def read_choice(value, name, choices) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(name, f"must be one of {', '.join(choices)}, got {value!r}")
    return value


def read_section(params: dict, key: str, name: str) -> dict:
    """A nested mapping of the params tree; {} where absent."""
    value = params.get(key)
    if value is None and key not in params:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(name, f"must be a mapping of settings, got {value!r}")
    return value
