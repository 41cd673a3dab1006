"""The JSON that rigreplay prints for programs to parse, as a JSON Schema (draft 2020-12) made
from the typed results themselves: ``LogResult`` / ``EventResult`` / ``Check`` (what ``analyze
--json`` and ``live --json`` print, and each log of ``batch --json``) and the batch table's row
(``batch_table.TABLE``: its columns, dtypes and units). The file ``result.schema.json`` beside
this module is this schema written out (``python -m rigreplay.replay.schema`` writes it again; a
test fails while the two differ), shipped in the wheel and documented in docs/results.md.

``SCHEMA_VERSION`` counts changes a parser must know of (a field removed, renamed or retyped):
bump it then. A field added is not a new version.
"""
from __future__ import annotations

import dataclasses
import json
import types
import typing
from enum import StrEnum
from pathlib import Path

SCHEMA_VERSION = 1
SCHEMA_FILE = Path(__file__).with_name("result.schema.json")
NUMBER = {"type": "number"}
FLOAT = {"type": ["number", "null"]}  # a float field: null where the value is not a number (NaN)
NULL = {"type": "null"}


def _of(tp) -> dict:
    """The JSON Schema of a field's type hint (the forms the result dataclasses use)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_of(a) for a in args]}
    if tp is type(None):
        return NULL
    if isinstance(tp, type) and issubclass(tp, StrEnum):
        return {"type": "string", "enum": [m.value for m in tp]}
    if tp is float:
        return FLOAT
    if tp is int:
        return {"type": "integer"}
    if tp is str:
        return {"type": "string"}
    if tp is bool:
        return {"type": "boolean"}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _of(args[0])}
        return {"type": "array", "prefixItems": [_of(a) for a in args], "minItems": len(args), "maxItems": len(args)}
    if dataclasses.is_dataclass(tp):
        return {"$ref": f"#/$defs/{tp.__name__}"}
    from .errors import ReplayError

    raise ReplayError("result schema", f"no JSON Schema for the type {tp!r} (a new field's type: add it here)")


def _object(cls, *, extra: dict | None = None, override: dict | None = None) -> dict:
    hints = typing.get_type_hints(cls)
    props = {f.name: (override or {}).get(f.name) or _of(hints[f.name]) for f in dataclasses.fields(cls)}
    props.update(extra or {})
    return {"type": "object", "description": " ".join((cls.__doc__ or "").split("\n\n")[0].split()),
            "properties": props, "required": sorted(props), "additionalProperties": False}


def _row() -> dict:
    from .batch_table import TABLE

    kinds = {"str": {"type": ["string", "null"]}, "int": {"type": ["integer", "null"]},
             "float": {"type": ["number", "null"]}}
    props = {c.name: kinds[c.dtype] | {"description": " ".join(x for x in (c.doc, f"[{c.unit}]" if c.unit else "") if x)}
             for c in TABLE}
    return {"type": "object", "description": "one row of the batch's summary table (summary.parquet / .csv): one "
            "event, or a log without one", "properties": props, "required": sorted(props),
            "additionalProperties": False}


def schema() -> dict:
    """The whole schema: an ``analyze`` result at the top, every part under ``$defs``."""
    from .analysis.checks import Check
    from .analysis.result import UNREADABLE, EventResult, LogResult, UnreadLog

    event = _object(EventResult, extra={"v_star_difference_mps": {"anyOf": [NUMBER, NULL]}})
    log = _object(LogResult, override={"events": {"type": "array", "items": {"$ref": "#/$defs/EventResult"}},
                                       "warnings": {"type": "array", "items": {"$ref": "#/$defs/Check"}}},
                  extra={"schema_version": {"const": SCHEMA_VERSION}})
    unread = _object(UnreadLog, override={"status": {"type": "string", "enum": [str(s) for s in UNREADABLE]}})
    batch = {"type": "object", "description": "what `batch --json` prints",
             "properties": {"schema_version": {"const": SCHEMA_VERSION},
                            "logs": {"type": "array", "items": {"anyOf": [{"$ref": "#/$defs/LogResult"},
                                                                          {"$ref": "#/$defs/UnreadLog"}]}},
                            "rows": {"type": "array", "items": {"$ref": "#/$defs/BatchRow"}}},
             "required": ["logs", "rows", "schema_version"], "additionalProperties": False}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": f"rigreplay-result-{SCHEMA_VERSION}",
            "title": "rigreplay results", "description": " ".join(__doc__.split("\n\n")[0].split()),
            "$ref": "#/$defs/LogResult",
            "$defs": {"LogResult": log, "EventResult": event, "Check": _object(Check), "UnreadLog": unread,
                      "BatchRow": _row(), "BatchOutput": batch}}


def text() -> str:
    """The schema as the JSON text of its file (indented, ending in a newline)."""
    return json.dumps(schema(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    SCHEMA_FILE.write_text(text(), encoding="utf-8")
    print(f"wrote {SCHEMA_FILE}")
