"""Reading a command's output while it runs (a server that prints its address and keeps going)."""
from __future__ import annotations

import os
import selectors
import subprocess
import time


def read_until(proc: subprocess.Popen, needle: str, timeout_s: float) -> str:
    """stdout up to ``needle`` and what came with it (or all of it, if the process ends first).
    Read from the pipe itself, not through the text stream: a ``readline`` there could take the
    needle's line into its buffer, where a wait on the pipe would no longer see it."""
    seen, fd = b"", proc.stdout.fileno()
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        while needle.encode() not in seen and time.monotonic() < deadline:
            if sel.select(timeout=0.2):
                chunk = os.read(fd, 65536)
                if not chunk:
                    break
                seen += chunk
    return seen.decode(errors="replace")
