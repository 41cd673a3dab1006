"""``rigreplay new``: a commented tire or rig file to start from."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write a commented tire or rig file to start from (every key, its unit, where to get it)"
DESCRIPTION = """\
Write a template of a tire file or a rig file: every key with its unit and what it is, the
paper's tire 2 / dynamometer as start values. It loads as it is; replace what you know, and
`rigreplay fit` fits the friction and the sidewall's damping and stiffness from your logs.

With --from LOG, what one of the tire's logs says replaces the paper's value, and the comment
says how it was found: a tire's rolling radius (drum over wheel speed while it rolls freely); a
rig's normal load (the measured F_z) and a hint of its drum mass (from the locked drum's
deceleration: a braking test measures M / mu, the value assumes mu = 0.8).

examples:
  rigreplay new tire my_tire.toml
  rigreplay new rig my_rig.toml
  rigreplay new tire my_tire.toml --from sample_logs/tire2_v10.blf
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``new``: the kind of file, where to write it, and ``--from`` a log (with its DBC and map)."""
    from ..templates import TEMPLATES

    p.add_argument("kind", choices=sorted(TEMPLATES), help="which file")
    p.add_argument("output", type=Path, metavar="OUT.toml", help="where to write it (never over an existing file)")
    p.add_argument("--from", dest="log", type=Path, metavar="LOG",
                   help="a log of this tire / rig: start values read from it (see above)")
    p.add_argument("--dbc", type=Path, metavar="DBC", help="the log's CAN database (default: its manifest's or beside it)")
    p.add_argument("--channels", type=Path, metavar="MAP.toml", help="the log's channel map (default: the sample rig's)")


def run(args: argparse.Namespace) -> int:
    """``new``: writes the commented template, with the start values ``--from`` a log gives; exit status 0,
    ``OutputError`` for a name that is not .toml or exists."""
    from ..atomic import atomic_path
    from ..errors import OutputError
    from ..templates import TEMPLATES

    if args.output.suffix.lower() != ".toml":
        raise OutputError(str(args.output), "a tire or rig file is a .toml file")
    if args.output.exists() or args.output.is_symlink():
        raise OutputError(str(args.output), "exists: not overwritten (choose another name)")
    text, found = TEMPLATES[args.kind], []
    if args.log is not None:
        from ..log_hints import fill, hints
        from ..logs import LogOptions, open_log

        found = hints(open_log(args.log, LogOptions(dbc=args.dbc, channels=args.channels)).recording(), args.kind)
        text = fill(text, found, args.log.name)
    with atomic_path(args.output) as tmp:
        tmp.write_text(text)
    print(f"wrote {args.output}: a {args.kind} file to edit (each key says its unit)")
    for h in found:
        print(f"  {h.key} = {h.value:.4g} from {args.log.name}: {h.how}")
    if args.log is not None and not found:
        print(f"  {args.log.name} gave no start value (no free rolling / braking event in it): the paper's kept")
    return 0
