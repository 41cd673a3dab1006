"""One line on stderr when a run starts compiling numba kernels (a fresh install, or a changed
source): otherwise the first run sits silent for half a minute.

numba caches compiled functions beside their modules (``cache=True``); a cache hit compiles
nothing. numba's event API reports each real compilation (``numba:compile``): the first one in
a process prints the notice. ``make setup`` compiles everything once, ahead
(``python -m rigreplay.replay.precompile``)."""
from __future__ import annotations

import os
import sys

MESSAGE = ("rigreplay: compiling the numerical kernels for this machine, once (about 30 s; cached for later runs; "
           "`make setup` or `python -m rigreplay.replay.precompile` does it ahead)")
_installed = False


def announce_compiling() -> None:
    """Install (once per process) the listener that prints MESSAGE at the first compilation."""
    global _installed
    if _installed:
        return
    _installed = True
    from numba.core import event

    class _Notice(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said and not os.environ.get("RIGREPLAY_QUIET_COMPILE"):
                self.said = True
                print(MESSAGE, file=sys.stderr, flush=True)

        def on_end(self, ev):
            pass

    event.register("numba:compile", _Notice())
