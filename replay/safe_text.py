"""Text that came from an input (a DBC's names, a log's metadata, a file name, an error quoting a
file), made harmless at the sink it goes to; each sink its own rule, applied where it writes:

- ``for_terminal``: control characters (ANSI escape sequences: clear the screen, set the title,
  rewrite a line) shown as escapes, not sent to the terminal;
- ``for_spreadsheet``: a CSV cell a spreadsheet would run as a formula (``=``, ``+``, ``-``, ``@``,
  a tab or carriage return first) prefixed with ``'`` (OWASP's CSV-injection advice), numbers left as
  they are;
- ``for_markdown``: HTML and Markdown's table syntax escaped (a ``<script>`` in a file name stays text);
- ``redact_urls``: a URL's password (``user:pw@``) and its query's signatures and tokens
  (``X-Amz-Signature``, ``sig``, ``token``, ...) replaced by ``***`` wherever a URL is shown or
  stored (the terminal, the batch's table and everything drawn from it, the remote cache's mark).
"""
from __future__ import annotations

import re

_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")  # (tab, newline, carriage return kept)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_USERINFO = re.compile(r"(?P<scheme>[a-zA-Z][a-zA-Z0-9+.-]*://)(?P<user>[^/@\s:]*):(?P<pw>[^/@\s]*)@")
_SECRET_QUERY = re.compile(r"(?i)(?P<key>[?&](?:x-amz-signature|x-amz-credential|x-amz-security-token|x-goog-signature|"
                           r"x-goog-credential|signature|sig|token|access_token|api_key|apikey|key|password|pwd|secret|"
                           r"credential|auth)=)(?P<value>[^&#\s]*)")


def redact_urls(text: str) -> str:
    """``text`` with every URL's password and secret query values as ``***``."""
    if "://" not in text and "=" not in text:
        return text
    text = _USERINFO.sub(lambda m: f"{m['scheme']}{m['user']}:***@", text)
    return _SECRET_QUERY.sub(lambda m: f"{m['key']}***", text)


def for_terminal(text: str) -> str:
    """``text`` with every control character but tab, newline and carriage return (a progress bar's)
    as a visible escape (``\\x1b``)."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


class TerminalSafe:
    """A text stream that writes ``for_terminal`` of what it is given (the CLI's stdout and stderr:
    whatever a command prints of an input's names reaches the terminal as text)."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        """Writes ``text`` with control characters escaped and URL secrets redacted; returns its length."""
        # (a file name's undecodable bytes, held as lone surrogates, shown as escapes, not an encoding error)
        safe = redact_urls(for_terminal(text)).encode("utf-8", "backslashreplace").decode("utf-8")
        self._stream.write(safe)
        return len(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def for_cell(value: str) -> str:
    """One CSV cell that a spreadsheet shows as text, never evaluates."""
    return "'" + value if value.startswith(_FORMULA_START) and not _is_number(value) else value


def _is_number(value: str) -> bool:
    try:
        float(value)
    except ValueError:
        return False
    return True


def for_spreadsheet(frame):
    """A polars frame whose string cells and column names are spreadsheet-safe (``for_cell``)."""
    import polars as pl

    strings = [c for c, t in frame.schema.items() if t == pl.Utf8]
    if strings:
        frame = frame.with_columns(pl.col(c).map_elements(for_cell, return_dtype=pl.Utf8) for c in strings)
    return frame.rename({c: for_cell(c) for c in frame.columns if for_cell(c) != c})


def for_markdown(text: str) -> str:
    """Inline Markdown text: HTML's special characters as entities, table pipes and backticks escaped,
    control characters as escapes."""
    out = for_terminal(str(text)).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return out.replace("|", "\\|").replace("`", "\\`").replace("\n", " ")
