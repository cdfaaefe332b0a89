"""A params file as rcl reads it: what rcl's own parser refuses, and a normalised copy it takes.

PyYAML (``simulate``, ``sweep``) reads ``initial_state: [1, -0.5]`` as a list of numbers; rcl, which
reads the file for every node, refuses a list whose items are not all of one YAML type ("Sequence
should be of same type"). ``list_problem`` names such a key in one line before rcl sees it, and
``normalised_copy`` writes the file with every number of a double-typed key as a decimal (and of
an integer-typed key as an integer), so that a node reads what ``simulate`` reads.
"""
from __future__ import annotations

import numbers
from pathlib import Path
from typing import Optional

import yaml

from .schema import find_key

__all__ = ["list_problem", "normalised", "normalised_copy"]

_DECIMAL_KINDS = ("number", "numbers")
_INTEGER_KINDS = ("integer", "integers")


def _trees(document):
    """(prefix, parameter tree) of each node section: the keys' dotted names start there."""
    if not isinstance(document, dict):
        return
    for section in document.values():
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            yield section["ros__parameters"]


def _leaves(tree: dict, prefix: str = ""):
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            yield from _leaves(value, name)
        else:
            yield name, value


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, numbers.Integral):
        return "integers"
    if isinstance(value, numbers.Real):
        return "decimals"
    return "strings" if isinstance(value, str) else type(value).__name__


def _as_decimals(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def list_problem(document) -> Optional[str]:
    """``key: what is wrong; how to write it`` for the first list rcl would refuse (lists of
    lists or mappings, items of mixed types), or None."""
    for tree in _trees(document):
        for name, value in _leaves(tree):
            if not isinstance(value, list):
                continue
            if any(isinstance(v, (list, dict)) for v in value):
                return f"{name}: must be a flat list (matrices are row-major lists), got {value!r}"
            kinds = sorted({_type_name(v) for v in value})
            if kinds == ["decimals", "integers"]:
                key = find_key(name)
                if key is not None and key.kind in _INTEGER_KINDS:
                    return f"{name}: a list mixing integers and decimals; write every value as a whole number"
                return (f"{name}: a list mixing integers and decimals; write every value with a decimal point, "
                        f"e.g. {_as_decimals(value)}")
            if len(kinds) > 1:
                return f"{name}: a list mixing {' and '.join(kinds)}; every item of a list must be of one type"
    return None


def _normal(name: str, value):
    key = find_key(name)
    items = value if isinstance(value, list) else [value]
    plain = all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items)
    if not plain or not items:
        return value
    if key is not None and key.kind in _INTEGER_KINDS:
        if all(float(v).is_integer() for v in items):
            items = [int(v) for v in items]
    elif (key is not None and key.kind in _DECIMAL_KINDS) or (key is None and isinstance(value, list)
                                                              and {_type_name(v) for v in items} == {"integers", "decimals"}):
        items = [float(v) for v in items]
    return items if isinstance(value, list) else items[0]


def normalised(document):
    """The document with the numbers of every schema key written as its type, and any other list
    mixing integers and decimals as decimals (a copy; everything else as it was)."""
    def walk(tree, prefix):
        out = {}
        for key, value in tree.items():
            name = f"{prefix}.{key}" if prefix else str(key)
            out[key] = walk(value, name) if isinstance(value, dict) else _normal(name, value)
        return out

    if not isinstance(document, dict):
        return document
    result = {}
    for node, section in document.items():
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            result[node] = {**section, "ros__parameters": walk(section["ros__parameters"], "")}
        else:
            result[node] = section
    return result


def normalised_copy(path, directory) -> str:
    """The params file to hand the nodes: ``path`` itself when rcl reads it as ``simulate`` does,
    else a normalised copy written to ``directory/params.yaml`` (comments are not kept) and its
    path. A file that cannot be read, or whose lists no normalising mends (strings beside
    numbers, lists of lists), is left as it is: the nodes name what is wrong with it."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return str(path)
    if list_problem(document) is None:
        return str(path)
    normal = normalised(document)
    if list_problem(normal) is not None:
        return str(path)
    target = Path(directory) / "params.yaml"
    with open(target, "w") as handle:
        handle.write(f"# {path.resolve()}, normalised for rcl: every number of a double-typed key a decimal\n")
        yaml.safe_dump(normal, handle, sort_keys=False)
    return str(target)
