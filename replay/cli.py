"""The ``rigreplay`` command line: one program, one module per subcommand.

A new subcommand is one module in ``replay/commands/`` plus one line in ``COMMANDS``.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings from the library (truncated logs, unknown ids...) as one plain line each."""
    from .safe_text import for_terminal

    print(for_terminal(f"warning: {message}"), file=sys.stderr)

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
    "inspect": "inspect",
    "bifurcation": "bifurcation",
    "design": "design",
    "simulate": "simulate",
    "live": "live",
    "play": "play",
    "new": "new",
}


class Parser(argparse.ArgumentParser):
    """argparse, with the CLI's contract for a mistake on the command line: one line
    ``error: <what>`` (and where to read more) on stderr, exit status 1."""

    def error(self, message: str):
        """Exits with status 1 and ``error: <message>`` on stderr; a mistyped command gets the nearest
        one suggested."""
        import difflib
        import re

        bad = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if bad:  # a command mistyped (or spelt the British way): the nearest one
            choices = re.findall(r"'([^']*)'", bad[2])
            near = difflib.get_close_matches(bad[1], choices, n=1, cutoff=0.6)
            if near:
                message = f"{message}; did you mean '{near[0]}'?"
        self.exit(1, f"error: {message} (see '{self.prog} --help')\n")


# options every command takes, before or after the command's name: (flags, add_argument keywords)
COMMON_OPTIONS = (
    (("--debug",), {"action": "store_true", "help": "show the full traceback on errors"}),
    (("--timeout",), {"type": float, "metavar": "S",
                      "help": "connect and read timeout of every network read, seconds (default 30)"}),
)


class MainParser(Parser):
    """The program's parser: the common options (``COMMON_OPTIONS``) are accepted after the command's
    name too (a subparser's copy leaves the value alone unless given). ``--timeout`` is applied
    before any argument is converted, since a log's URL is fetched as it is parsed; warnings said
    while parsing (a fetched log's) print as the CLI's one-line warnings."""

    def parse_known_args(self, args=None, namespace=None):
        """Sets ``--timeout`` (s; an error unless a number > 0) before parsing the arguments, and
        shows warnings as the CLI's lines."""
        import math

        from .remote import set_timeout

        argv = list(sys.argv[1:] if args is None else args)
        warnings.showwarning = _show_warning
        for i, a in enumerate(argv):
            text = argv[i + 1] if a == "--timeout" and i + 1 < len(argv) else a.partition("=")[2]
            if a == "--timeout" or a.startswith("--timeout="):
                try:
                    seconds = float(text)
                except ValueError:
                    seconds = math.nan
                if not (math.isfinite(seconds) and seconds > 0):
                    self.error(f"argument --timeout: must be a number of seconds > 0, got {text!r}")
                set_timeout(seconds)
        return super().parse_known_args(argv, namespace)


def version_text() -> str:
    """rigreplay's version and the rerun-sdk it writes .rrd files for (they are version-bound)."""
    from importlib.metadata import PackageNotFoundError, version

    def of(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return f"rigreplay {of('rigreplay')} (rerun-sdk {of('rerun-sdk')}, .rrd files for that viewer version)"


class VersionAction(argparse.Action):
    """``--version``: ``version_text()``, read from the installed metadata only when asked."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default,
                         help=help or "show the version (and the rerun-sdk the .rrd files are for) and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())  # on stdout, as argparse's own version action
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The ``rigreplay`` parser: the common options, ``--version`` and one subparser per command of
    ``COMMANDS`` (its module's ``add_arguments``; ``run`` as ``_run``)."""
    parser = MainParser(
        prog="rigreplay",
        description="Replay locked-wheel braking tests from tire-rig logs beside the torsional-oscillation "
        "model (Wang, Ayalew et al. 2014): growth rate of the ring-vs-hub oscillation and the "
        "de-stabilizing speed v*, in the Rerun viewer or .rrd files.",
    )
    for flags, kw in COMMON_OPTIONS:
        parser.add_argument(*flags, **kw)
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"rigreplay.replay.commands.{module_name}")
        p = sub.add_parser(name, help=module.HELP, description=module.DESCRIPTION,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        for flags, kw in COMMON_OPTIONS:  # after the command's name as well (SUPPRESS: never resets the value)
            p.add_argument(*flags, **kw, default=argparse.SUPPRESS)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The ``rigreplay`` command line: parse ``argv`` (default ``sys.argv[1:]``), run the command, and
    return its exit status; a user's mistake is one ``error: ...`` line (status 1), a bug one line too
    (the traceback with ``--debug``)."""
    from .startup import prepare

    prepare()  # before any command imports numpy / scipy (startup.py)


    from .safe_text import TerminalSafe

    streams = sys.stdout, sys.stderr
    # what is printed of an input (its names, a URL's credentials) reaches the terminal as text, redacted
    sys.stdout, sys.stderr = TerminalSafe(sys.stdout), TerminalSafe(sys.stderr)
    from ..decoders.notes import saying

    try:
        # what the library notices and no command shows itself (decoders/notes.py), a warning line each
        with saying(lambda message: _show_warning(message, UserWarning, "", 0)):
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, or a mistake on the command line (already said on stderr)
                return int(exc.code or 0)
            warnings.showwarning = _show_warning
            quiet_libraries(debug=args.debug)
            return _run(args)
    finally:
        sys.stdout, sys.stderr = streams


def _run(args) -> int:
    from .errors import describe, user_errors

    try:
        return int(args._run(args) or 0)
    except user_errors() as exc:
        if args.debug:
            import traceback

            traceback.print_exc()
        from ..decoders.notes import attached
        from .safe_text import for_terminal

        for said in attached(exc):  # what reading noticed before it stopped: the why, first
            print(for_terminal(f"warning: {said}"), file=sys.stderr)
        print(for_terminal(f"error: {describe(exc)}"), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not a user error: still one line, the traceback on request
        if args.debug:
            import traceback

            traceback.print_exc()
        from .safe_text import for_terminal

        print(for_terminal(f"error: internal error in '{args.command}': {exc!r} (run with --debug for the traceback)"),
              file=sys.stderr)
        return 1


def entry() -> None:
    """The ``rigreplay`` program (console script and ``python -m``): ``main``, then the process
    ends without tearing the interpreter down — freeing some 1400 modules, numba's LLVM state
    and the thread pools of the numerical libraries takes ~0.2 s of every command's wall time and
    does nothing a finished command needs. By then every output is closed (written atomically,
    streams flushed); the exit handlers still run (atexit: logging, multiprocessing, weakref
    finalizers such as temporary folders), and threads that are not daemons are waited for, as
    at a normal exit."""
    import atexit
    import contextlib
    import os
    import threading

    rc = main()
    for t in threading.enumerate():
        if t is not threading.current_thread() and not t.daemon:
            t.join()
    atexit._run_exitfuncs()  # (what Python's own exit runs; os._exit below would skip them)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed pipe (| head): nothing more to say
            stream.flush()
    os._exit(rc)


if __name__ == "__main__":  # pragma: no cover
    entry()
