"""``rigreplay inspect``: what a log holds (CAN ids, messages, signals; MCAP topics, fields), and a
channel map proposed from what its signals do."""
from __future__ import annotations

import argparse
import json
import math
import textwrap
from pathlib import Path

from . import _types as T

HELP = "list what a log holds (ids, messages, signals, topics) and propose a channel map for it"
DESCRIPTION = """\
An inventory of a rig log before any channel map. A CAN log (any python-can format, decoded with
--dbc; raw CAN in MCAP too): every CAN id seen (frames, rate, first/last time) with its DBC message
or "not in the DBC", and every signal of every message present: the DBC's unit and range (its
min/max, else what the bits allow) beside what the data show: samples, rate, min/max in the DBC's
unit, the share of samples at the range's limits (saturation) and when, and the gaps (steps over 3
median periods). An MCAP file: every topic and numeric field. Times: s from the log's first frame.
--json prints the same, typed.

--propose-map MAP.toml recognises the roles the analysis needs from what the signals do in the
braking test (the drum's smooth fall to 0, the wheel and ring dropping to 0 at the lock, the ring's
oscillation after it, the brake's step just before it, the near-constant load ...), writes them as
a channel map (ambiguous roles commented out with their candidates; units the DBC does not give
inferred and written) and prints each role's evidence and confidence. docs/channels.md explains
the map and the rules.

examples:
  rigreplay inspect new_rig.blf --dbc new_rig.dbc
  rigreplay inspect new_rig.blf --dbc new_rig.dbc --propose-map new_rig_channels.toml
  rigreplay inspect sample_logs/tire2_v10.mcap --json
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``inspect``: the log, the DBC, ``--json`` and ``--propose-map``."""
    p.add_argument("log", type=T.log_path, metavar="LOG",
                   help="rig log: CAN (any python-can format) or .mcap; a path or a URL fsspec reads")
    p.add_argument("--dbc", type=Path, metavar="DBC",
                   help="CAN database (default: the manifest's, or the one .dbc beside the log)")
    p.add_argument("--json", action="store_true", help="print the inventory (and the proposal) as JSON")
    p.add_argument("--propose-map", type=Path, metavar="MAP.toml",
                   help="write a channel map proposed from the signals' behaviour, and print why")


def to_json(obj):
    """The inventory's and the proposal's typed objects as JSON values (``serialise.plain``: without
    the fields marked ``json: False``, the decimated traces)."""
    from ..serialise import plain

    return plain(obj)


# ---------------------------------------------------------------- the inventory as a table


def _num(x: float | None, fmt: str = ".4g") -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


def _limits(st) -> str:
    """Where the signal sat at its range's limits: share and span per limit."""
    parts = [f"{name} {100 * s.share:.1f} % ({s.t_first_s:.2f}-{s.t_last_s:.2f} s)"
             for name, s in (("min", st.at_min), ("max", st.at_max)) if s is not None and s.share > 0]
    return ", ".join(parts) or "-"


def _signal_rows(signals) -> list[str]:
    rows = []
    for s in signals:
        st, d = s.stats, s.dbc
        unit = (d.unit if d is not None else "") or "-"
        dbc_range = f"{_num(d.minimum)}..{_num(d.maximum)}{'' if d.range_from == 'dbc' else ' (bits)'}" if d else "-"
        rows.append(f"    {s.name:24s} {unit:7s} {st.n_samples:9d} {_num(st.rate_hz, '9.1f')} {dbc_range:>22s} "
                    f"{_num(st.value_min):>10s} {_num(st.value_max):>10s} {st.n_gaps:5d}  {_limits(st)}")
        if d is not None and d.comment:
            rows.append(f"      ({d.comment})")
    return rows


SIGNAL_HEADER = (f"    {'signal':24s} {'unit':7s} {'samples':>9s} {'rate[Hz]':>9s} {'range (DBC)':>22s} "
                 f"{'min':>10s} {'max':>10s} {'gaps':>5s}  at the range's limits")


def print_inventory(inv) -> None:
    """The inventory on stdout: the log, then each CAN id (and its signals) or MCAP topic (and its fields)."""
    what = (f"CAN log, {inv.n_frames} frames ({inv.n_error_frames} error frames)" if inv.family == "can"
            else f"MCAP, {len(inv.topics)} topics" + (f", {inv.n_frames} raw CAN frames" if inv.n_frames else ""))
    print(f"{inv.path}: {what} over {inv.duration_s:.2f} s; DBC {inv.dbc or 'none'}")
    for i in inv.can_ids:
        ident = f"0x{i.arbitration_id:X}" + (" (ext)" if i.is_extended else "")
        print(f"  {ident:16s} {i.n_frames:9d} frames {i.rate_hz:9.1f} Hz  t {i.t_first_s:.3f}-{i.t_last_s:.3f} s  "
              f"{i.message or 'not in the DBC'}" + (f"  ({i.comment})" if i.comment else ""))
        if i.signals:
            print(SIGNAL_HEADER)
            print("\n".join(_signal_rows(i.signals)))
    for tp in inv.topics:
        print(f"  {tp.topic} [{tp.schema or 'no schema'}] {tp.n_messages} messages {tp.rate_hz:.1f} Hz  "
              f"t {tp.t_first_s:.3f}-{tp.t_last_s:.3f} s")
        if tp.fields:
            print(SIGNAL_HEADER.replace("signal  ", "field   ").replace("range (DBC)", "-"))
            print("\n".join(_signal_rows(tp.fields)))
    if inv.notes:
        print(f"  {len(inv.notes)} note(s) from reading (on stderr)")


# ---------------------------------------------------------------- the proposal as a channel map


def _source(c) -> str:
    """A candidate as one source of a channel map (default_channels.toml's format)."""
    keys = ({"topic": c.owner, "field": c.name, "unit": c.unit} if c.mcap else
            {"signal": c.key, **({"unit": c.unit} if c.unit is not None else {})})
    body = ", ".join(f"{k} = {json.dumps(v)}" for k, v in keys.items())
    return f"{{ {body}{', sign = -1' if c.sign < 0 else ''} }}"


def _comment(text: str, indent: str = "# ") -> list[str]:
    return textwrap.wrap(text, 110, initial_indent=indent, subsequent_indent=indent) or [indent.rstrip()]


def map_text(proposal, log: Path, dbc: str | None) -> str:
    """The proposal as a channel map: each role with its evidence above it; an ambiguous one commented
    out with its candidates; an optional role not found with ``sources = []`` (not read)."""
    from ...decoders.channels import ROLES

    out = _comment(f"Channel map proposed by `rigreplay inspect --propose-map` from {log}"
                   + (f" (DBC {dbc})" if dbc else "") + ": each role recognised from what its signal does in the "
                   "braking test; the evidence and the confidence (0-1) are above each. Check them (docs/channels.md).")
    for r in proposal.roles:
        required, c = ROLES[r.role].required, r.chosen
        out.append("")
        if c is not None and not r.ambiguous:
            out += _comment(f"{c.evidence} (confidence {r.confidence:.2f})")
            out += [f"[roles.{r.role}]", f"sources = [ {_source(c)} ]"]
        elif c is not None:
            out += _comment(f"AMBIGUOUS (confidence {r.confidence:.2f}): uncomment the right candidate")
            out += [f"# [roles.{r.role}]"] + [f"# sources = [ {_source(x)} ]  # {x.score:.2f}: {x.evidence[:80]}"
                                              for x in r.candidates]
        elif required:
            out += _comment(f"NOT FOUND: the analysis needs {r.role} ({ROLES[r.role].what}); map it by hand")
            out += [f"# [roles.{r.role}]", '# sources = [ { signal = "Message.Signal" } ]']
        else:
            out += _comment(f"not recognised in this log: {ROLES[r.role].what} is not read (name its signal to read it)")
            out += [f"[roles.{r.role}]", "sources = []"]
    return "\n".join(out) + "\n"


def _propose(args, inv):
    """The proposal; where the traces were decimated (a long log), the test re-read at full rate."""
    from ...decoders.notes import collecting
    from ...decoders.propose import propose
    from ..logs import LogOptions, open_log

    proposal = propose(inv)
    if proposal.test_window_s and any(s.trace is not None and s.trace.per_bucket > 1 for s in inv.signals()):
        with collecting():  # its notes were said once already
            proposal = propose(open_log(args.log, LogOptions(dbc=args.dbc)).inventory(window_s=proposal.test_window_s))
    return proposal


def write_map(path: Path, text: str) -> None:
    """Written atomically, and read back as a channel map before it takes the final name."""
    from ...decoders.channels import load_map
    from ..atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(text)
        load_map(tmp)


def print_proposal(proposal, args, inv) -> None:
    """The proposed map on stdout: each role's signal, confidence and evidence, and the command to run next."""
    test = (f"the lock at t {proposal.t_lock_s:.3f} s" if proposal.t_lock_s is not None else "no braking test found") \
        + (f", R {proposal.radius_m:.3f} m" if proposal.radius_m else "")
    print(f"wrote {args.propose_map}: a channel map proposed from the signals' behaviour ({test})")
    for r in proposal.roles:
        c = r.chosen
        if c is None:
            print(f"  {r.role:18s} -  not recognised")
            continue
        unit = f" [{c.unit} inferred]" if c.unit is not None and not c.mcap else ""
        flag = "AMBIGUOUS, commented out: " if r.ambiguous else ""
        print(f"  {r.role:18s} {c.key}{unit}  confidence {r.confidence:.2f}")
        print("\n".join(textwrap.wrap(flag + c.evidence, 110, initial_indent=" " * 6, subsequent_indent=" " * 6)))
    dbc = f" --dbc {inv.dbc}" if inv.dbc else ""
    print(f"next: rigreplay analyze {args.log}{dbc} --channels {args.propose_map} --tire TIRE.toml --rig RIG.toml")


def _refuse_inputs(args: argparse.Namespace, inv=None) -> None:
    """The map must not overwrite what is read: the log, its manifest, the DBC named or found, the
    files the manifest names beside it (links resolved: a symlink to an input is that input)."""
    from ...decoders.formats import manifest_path
    from ...decoders.recording import read_manifest
    from ..atomic import refuse_inputs

    log = Path(str(args.log))
    inputs = [log, manifest_path(log), args.dbc, getattr(inv, "dbc", None)]
    try:
        meta = read_manifest(log) if log.exists() else {}
    except Exception:  # noqa: BLE001 -- a bad manifest is the reader's to report
        meta = {}
    inputs += [log.parent / v for k, v in meta.items() if k.endswith(("_file", "dbc")) and isinstance(v, str)]
    refuse_inputs(args.propose_map, inputs, what="proposed channel map")


def run(args: argparse.Namespace) -> int:
    """``inspect``: prints what the log holds (or its JSON), and writes a proposed channel map with
    ``--propose-map``; exit status 0."""
    from ..logs import LogOptions, open_log

    if args.propose_map is not None:
        _refuse_inputs(args)  # before any work
    inv = open_log(args.log, LogOptions(dbc=args.dbc)).inventory()
    if args.propose_map is not None:
        _refuse_inputs(args, inv)
    proposal = None
    if args.propose_map is not None:
        proposal = _propose(args, inv)
        write_map(args.propose_map, map_text(proposal, args.log, inv.dbc))
    if args.json:
        from ..serialise import dumps

        doc = to_json(inv)  # the schema's InspectOutput (replay/schema.py)
        if proposal is not None:
            doc["proposal"] = {"map": str(args.propose_map), **to_json(proposal)}
        print(dumps(doc))
        return 0
    print_inventory(inv)
    if proposal is not None:
        print_proposal(proposal, args, inv)
    return 0
