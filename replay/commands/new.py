"""``rigreplay new``: a commented tire or rig file to start from."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write a commented tire or rig file to start from (every key, its unit, where to get it)"
DESCRIPTION = """\
Write a template of a tire file or a rig file: every key with its unit and what it is, the
paper's tire 2 / dynamometer as start values. It loads as it is; replace what you know, and
`rigreplay fit` fits the friction and the sidewall's damping and stiffness from your logs.

examples:
  rigreplay new tire my_tire.toml
  rigreplay new rig my_rig.toml
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..templates import TEMPLATES

    p.add_argument("kind", choices=sorted(TEMPLATES), help="which file")
    p.add_argument("output", type=Path, metavar="OUT.toml", help="where to write it (never over an existing file)")


def run(args: argparse.Namespace) -> int:
    from ..atomic import atomic_path
    from ..errors import OutputError
    from ..templates import TEMPLATES

    if args.output.suffix.lower() != ".toml":
        raise OutputError(str(args.output), "a tire or rig file is a .toml file")
    if args.output.exists() or args.output.is_symlink():
        raise OutputError(str(args.output), "exists: not overwritten (choose another name)")
    with atomic_path(args.output) as tmp:
        tmp.write_text(TEMPLATES[args.kind])
    print(f"wrote {args.output}: a {args.kind} file to edit (each key says its unit)")
    return 0
