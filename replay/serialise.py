"""Typed objects as JSON values and back, the one way every command writes them (``analyze --json``,
``batch --json``, ``inspect --json``, the batch cache's traces): dataclasses as objects (without
the fields marked ``metadata={"json": False}``), enums as their values, tuples, lists and numpy
arrays as lists, numpy scalars as numbers, non-finite numbers as null (JSON has no NaN)."""
from __future__ import annotations

import dataclasses
import math
from enum import Enum


def plain(obj):
    """``obj`` as plain JSON data (see the module doc)."""
    if isinstance(obj, Enum):
        return obj.value
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.metadata.get("json", True)}
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return [plain(x) for x in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # numpy arrays and scalars
        return plain(obj.tolist())
    return None if isinstance(obj, float) and not math.isfinite(obj) else obj


def dumps(obj, *, indent: int | None = 2, ascii_only: bool = True) -> str:
    """``obj`` as JSON text (``plain``; strict JSON: no NaN; non-ASCII as ``\\u`` escapes, so a file
    name's undecodable bytes, kept by Python as lone surrogates, are written too): what every
    command prints and writes for programs to read. ``ascii_only=False``: a text known to be
    valid Unicode (the schema file) with its characters as they are."""
    import json

    return json.dumps(plain(obj), indent=indent, allow_nan=False, ensure_ascii=ascii_only)


def typed(tp, data):
    """``plain``'s inverse: the JSON value ``data`` as the type ``tp`` (a dataclass, by its fields'
    type hints; an Enum from its value; ``X | None``; ``tuple[X, ...]`` and ``tuple[X, Y]``;
    ``np.ndarray`` of floats, null as NaN; a float's null as NaN where the field cannot be None).
    Unknown fields of a dataclass are refused (a cache or file of another schema): ``ReplayError``."""
    import types
    import typing

    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return typed(inner[0], data) if len(inner) == 1 else data
    if dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        names = {f.name for f in dataclasses.fields(tp) if f.init}
        unknown = set(data) - names
        if unknown:
            from .errors import ReplayError

            raise ReplayError(tp.__name__, f"unknown field(s) {', '.join(sorted(unknown))} (another schema's)")
        return tp(**{k: typed(hints[k], v) for k, v in data.items()})
    if isinstance(tp, type) and issubclass(tp, Enum):
        return tp(data)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(typed(args[0], x) for x in data)
        return tuple(typed(a, x) for a, x in zip(args, data, strict=True))
    if tp is float:
        return math.nan if data is None else float(data)
    if getattr(tp, "__name__", "") == "ndarray":
        import numpy as np

        return np.asarray([np.nan if x is None else x for x in data], float)
    return data
