"""The JSON that rigreplay prints for programs to parse, as a JSON Schema (draft 2020-12) made
from the typed results themselves: ``LogResult`` / ``EventResult`` / ``Check`` (what ``analyze
--json`` and ``live --json`` print, and each log of ``batch --json``), the batch table's row
(``batch_table.TABLE``: its columns, dtypes and units), and every other command's ``--json``
(``InspectOutput``, ``BifurcationOutput``, ``DesignOutput``, ``FitOutput``: the inventory, the
model's v* and sweeps, a design and a fit, each the typed object the command prints through
``serialise.dumps``). The file ``result.schema.json`` beside
this module is this schema written out (``python -m rigreplay.replay.schema`` writes it again; a
test fails while the two differ), shipped in the wheel and documented in docs/results.md.

``SCHEMA_VERSION`` counts changes a parser must know of (a field removed, renamed or retyped):
bump it then. A field added is not a new version.
"""
from __future__ import annotations

import dataclasses
import types
import typing
from enum import StrEnum
from pathlib import Path

SCHEMA_VERSION = 1
SCHEMA_FILE = Path(__file__).with_name("result.schema.json")
NUMBER = {"type": "number"}
FLOAT = {"type": ["number", "null"]}  # a float field: null where the value is not a number (NaN)
NULL = {"type": "null"}


def _of(tp, todo: list) -> dict:
    """The JSON Schema of a field's type hint (the forms the result dataclasses use); a dataclass
    met is a reference, its definition queued on ``todo``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_of(a, todo) for a in args]}
    if tp is type(None):
        return NULL
    if isinstance(tp, type) and issubclass(tp, StrEnum):
        return {"type": "string", "enum": [m.value for m in tp]}
    simple = {float: FLOAT, int: {"type": "integer"}, str: {"type": "string"}, bool: {"type": "boolean"},
              list: {"type": "array"}}
    if tp in simple:
        return simple[tp]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _of(args[0], todo)}
        return {"type": "array", "prefixItems": [_of(a, todo) for a in args], "minItems": len(args),
                "maxItems": len(args)}
    if origin is list:
        return {"type": "array", "items": _of(args[0], todo)}
    if origin is dict:
        return {"type": "object", "additionalProperties": _of(args[1], todo)}
    if dataclasses.is_dataclass(tp):
        todo.append(tp)
        return {"$ref": f"#/$defs/{tp.__name__}"}
    from .errors import ReplayError

    raise ReplayError("result schema", f"no JSON Schema for the type {tp!r} (a new field's type: add it here)")


def _object(cls, todo: list, *, extra: dict | None = None, override: dict | None = None,
            optional: tuple[str, ...] = ()) -> dict:
    """A dataclass as a strict JSON object: its fields (but those ``serialise.plain`` leaves out,
    ``metadata={"json": False}``), every one required but ``optional``."""
    hints = typing.get_type_hints(cls)
    props = {f.name: (override or {}).get(f.name) or _of(hints[f.name], todo) for f in dataclasses.fields(cls)
             if f.metadata.get("json", True)}
    props.update(extra or {})
    return {"type": "object", "description": " ".join((cls.__doc__ or "").split("\n\n")[0].split()),
            "properties": props, "required": sorted(set(props) - set(optional)), "additionalProperties": False}


def _row() -> dict:
    from .batch_table import TABLE

    kinds = {"str": {"type": ["string", "null"]}, "int": {"type": ["integer", "null"]},
             "float": {"type": ["number", "null"]}}
    props = {c.name: kinds[c.dtype] | {"description": " ".join(x for x in (c.doc, f"[{c.unit}]" if c.unit else "") if x)}
             for c in TABLE}
    return {"type": "object", "description": "one row of the batch's summary table (summary.parquet / .csv): one "
            "event, or a log without one", "properties": props, "required": sorted(props),
            "additionalProperties": False}


def _command_outputs(todo: list) -> dict:
    """Every command's ``--json`` beyond analyze's (the schema's top): batch's, inspect's (the
    inventory, with the proposed map), bifurcation's (one load, or a sweep), design's and fit's."""
    from ..decoders.inventory import Inventory
    from ..decoders.propose import Proposal
    from .fit_document import FitDocument
    from .model_output import DesignOutput, ModelSweep, ModelVStar

    batch = {"type": "object", "description": "what `batch --json` prints",
             "properties": {"schema_version": {"const": SCHEMA_VERSION},
                            "logs": {"type": "array", "items": {"anyOf": [{"$ref": "#/$defs/LogResult"},
                                                                          {"$ref": "#/$defs/UnreadLog"}]}},
                            "rows": {"type": "array", "items": {"$ref": "#/$defs/BatchRow"}}},
             "required": ["logs", "rows", "schema_version"], "additionalProperties": False}
    proposed = _object(Proposal, todo, extra={"map": {"type": "string", "description": "the map file written"}})
    inspect = _object(Inventory, todo, extra={"proposal": {"$ref": "#/$defs/ProposedMap"}}, optional=("proposal",))
    inspect["description"] = "what `inspect --json` prints: " + inspect["description"]
    return {"BatchOutput": batch, "InspectOutput": inspect, "ProposedMap": proposed,
            "BifurcationOutput": {"anyOf": [{"$ref": f"#/$defs/{_queued(ModelVStar, todo)}"},
                                            {"$ref": f"#/$defs/{_queued(ModelSweep, todo)}"}],
                                  "description": "what `bifurcation --json` prints"},
            "DesignOutput": _object(DesignOutput, todo), "FitOutput": {"$ref": f"#/$defs/{_queued(FitDocument, todo)}",
                                                                     "description": "fit --json and FITTED.fit.json"}}


def _queued(cls, todo: list) -> str:
    todo.append(cls)
    return cls.__name__


def schema() -> dict:
    """The whole schema: an ``analyze`` result at the top, every part under ``$defs``."""
    from .analysis.result import UNREADABLE, EventResult, LogResult, UnreadLog

    todo: list = []
    event = _object(EventResult, todo, extra={"v_star_difference_mps": {"anyOf": [NUMBER, NULL]}})
    log = _object(LogResult, todo, override={"events": {"type": "array", "items": {"$ref": "#/$defs/EventResult"}}},
                  extra={"schema_version": {"const": SCHEMA_VERSION}})
    unread = _object(UnreadLog, todo, override={"status": {"type": "string", "enum": [str(s) for s in UNREADABLE]}})
    defs = {"LogResult": log, "EventResult": event, "UnreadLog": unread, "BatchRow": _row(), **_command_outputs(todo)}
    while todo:  # every dataclass a definition refers to, defined once
        cls = todo.pop()
        if cls.__name__ not in defs:
            defs[cls.__name__] = _object(cls, todo)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": f"rigreplay-result-{SCHEMA_VERSION}",
            "title": "rigreplay results", "description": " ".join(__doc__.split("\n\n")[0].split()),
            "$ref": "#/$defs/LogResult", "$defs": dict(sorted(defs.items()))}


def text() -> str:
    """The schema as the JSON text of its file (indented, ending in a newline)."""
    from .serialise import dumps

    return dumps(schema(), ascii_only=False) + "\n"


if __name__ == "__main__":
    SCHEMA_FILE.write_text(text(), encoding="utf-8")
    print(f"wrote {SCHEMA_FILE}")
