"""Argument types that check a flag's value where it is parsed, so a user mistake is a one-line
error naming the flag (``error: argument --load-n: ...``), never a failure deep in the model."""
from __future__ import annotations

import argparse
import math


def _number(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return x


def positive(text: str) -> float:
    """A finite number > 0."""
    x = _number(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return x


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    x = _number(text)
    if x < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return x


def in_range(lo: float, hi: float, unit: str):
    """A finite number in (lo, hi]."""
    def check(text: str) -> float:
        x = _number(text)
        if not lo < x <= hi:
            raise argparse.ArgumentTypeError(f"must be in ({lo:g}, {hi:g}] {unit}, got {text!r}")
        return x
    check.__name__ = f"number in ({lo:g}, {hi:g}] {unit}"
    return check


def _whole(text: str, minimum: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if n < minimum:
        raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {text!r}")
    return n


def natural(text: str) -> int:
    """A whole number >= 0."""
    return _whole(text, 0)


def whole_positive(text: str) -> int:
    """A whole number >= 1 (worker counts): 0 and -3 get the same one-line error."""
    return _whole(text, 1)


def port(text: str) -> int:
    """A TCP port, 1..65535."""
    n = natural(text)
    if not 0 < n < 65536:
        raise argparse.ArgumentTypeError(f"must be a port in 1..65535, got {text!r}")
    return n


RERUN_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


def viewer_url(text: str) -> str:
    """A Rerun viewer's address (``rerun://``, ``rerun+http://`` or ``rerun+https://``), or empty."""
    if text and not text.startswith(RERUN_SCHEMES):
        raise argparse.ArgumentTypeError(f"a viewer address starts with one of {', '.join(RERUN_SCHEMES)} "
                                         f"(e.g. rerun+http://127.0.0.1:9876/proxy), got {text!r}")
    return text


def log_path(text: str):
    """A log on this machine, or a URL fsspec reads (fetched once into ~/.cache/rigreplay/remote)."""
    from pathlib import Path

    from ...models.errors import RigreplayError
    from ..remote import explain, is_url, localize

    if not is_url(text):
        return Path(text)
    try:
        return localize(text)
    except RigreplayError as exc:  # remote.RemoteError: says why (no host, refused, no answer, HTTP status)
        what = getattr(exc, "what", str(exc))
        raise argparse.ArgumentTypeError(f"{text}: {what}") from None
    except (OSError, ValueError, ImportError) as exc:  # fsspec: unknown protocol, a bad URL
        raise argparse.ArgumentTypeError(f"{text}: cannot be fetched ({explain(text, exc)})") from None


SIGNALS_HELP = ("the log's own signals in the .rrd besides the mapped roles, under /log/ (shell patterns on "
                "Message.Signal or topic.field, repeatable; default every one; 'none': none)")


def signal_patterns(values: list[str] | None) -> tuple[str, ...]:
    """``--signals`` as given -> the patterns (none given: every signal; 'none': no signal)."""
    if not values:
        return ("*",)
    return () if values == ["none"] else tuple(values)
