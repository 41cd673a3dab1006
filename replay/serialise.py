"""Typed objects as JSON values, the one way every command writes them (``analyze --json``,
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
