"""The ``rigreplay`` command line: one program, one module per subcommand.

A new subcommand is one module in ``replay/commands/`` plus one line in ``COMMANDS``.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import traceback
import warnings


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings from the library (truncated logs, unknown ids...) as one plain line each."""
    print(f"warning: {message}", file=sys.stderr)

def quiet_libraries(*, debug: bool) -> None:
    """The libraries' own log lines (python-can, cantools, asammdf; rerun's Rust log with its
    colour codes) stay off stderr, where the CLI's one-line errors and warnings go; --debug
    lets them through."""
    import logging
    import os

    if debug:
        return
    os.environ.setdefault("RUST_LOG", "error")
    for name in ("can", "cantools", "asammdf", "distributed"):
        logging.getLogger(name).setLevel(logging.ERROR)


# name -> module under rigreplay.replay.commands (imported only when that command runs)
COMMANDS = {
    "analyze": "analyze",
    "export": "export",
    "view": "view",
    "batch": "batch",
    "report": "report",
    "fit": "fit",
    "decode": "decode",
    "bifurcation": "bifurcation",
    "design": "design",
    "simulate": "simulate",
}


class Parser(argparse.ArgumentParser):
    """argparse, with the CLI's contract for a mistake on the command line: one line
    ``error: <what>`` (and where to read more) on stderr, exit status 1."""

    def error(self, message: str):
        self.exit(1, f"error: {message} (see '{self.prog} --help')\n")


def version_text() -> str:
    """rigreplay's version and the rerun-sdk it writes .rrd files for (they are version-bound)."""
    from importlib.metadata import PackageNotFoundError, version

    def of(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return f"rigreplay {of('rigreplay')} (rerun-sdk {of('rerun-sdk')}, .rrd files for that viewer version)"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="rigreplay",
        description="Replay locked-wheel braking tests from tire-rig logs beside the torsional-oscillation "
        "model (Wang, Ayalew et al. 2014): growth rate of the ring-vs-hub oscillation and the "
        "de-stabilizing speed v*, in the Rerun viewer or .rrd files.",
    )
    parser.add_argument("--debug", action="store_true", help="show the full traceback on errors")
    parser.add_argument("--version", action="version", version=version_text())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"rigreplay.replay.commands.{module_name}")
        p = sub.add_parser(name, help=module.HELP, description=module.DESCRIPTION,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .errors import describe, user_errors

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a mistake on the command line (already said on stderr)
        return int(exc.code or 0)
    warnings.showwarning = _show_warning
    quiet_libraries(debug=args.debug)
    try:
        return int(args._run(args) or 0)
    except user_errors() as exc:
        if args.debug:
            traceback.print_exc()
        print(f"error: {describe(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not a user error: still one line, the traceback on request
        if args.debug:
            traceback.print_exc()
        print(f"error: internal error in '{args.command}': {exc!r} (run with --debug for the traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
