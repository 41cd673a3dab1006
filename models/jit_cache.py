"""One line on stderr when a run is about to compile numba kernels (a fresh install, or a
changed source): otherwise the first run sits silent for half a minute.

numba caches a compiled function beside its module (``__pycache__/<module>.<function>-<line>
.py311.nbi``), or under ``NUMBA_CACHE_DIR`` / ``~/.cache/numba`` when that is not writable; a
module with no index there will compile on first use. ``make setup`` compiles everything once
(``python -m rigreplay.replay.precompile``)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

_said = False
MESSAGE = ("rigreplay: compiling the numerical kernels for this machine, once (about 30 s; cached for later runs; "
           "`make setup` or `python -m rigreplay.replay.precompile` does it ahead)")


def _cached(module_file: str) -> bool:
    here = Path(module_file)
    places = [here.parent / "__pycache__"]
    for extra in (os.environ.get("NUMBA_CACHE_DIR"), str(Path.home() / ".cache" / "numba")):
        if extra and Path(extra).is_dir():
            places += [p for p in Path(extra).rglob("__pycache__") if here.parent.name in str(p)] or [Path(extra)]
    return any(any(p.glob(f"{here.stem}.*.nbi")) for p in places if p.is_dir())


def notice_if_cold(module_file: str) -> None:
    """Say once per process that compiling is about to happen, if ``module_file``'s kernels are
    not in numba's cache."""
    global _said
    if _said or os.environ.get("RIGREPLAY_QUIET_COMPILE") or _cached(module_file):
        return
    _said = True
    print(MESSAGE, file=sys.stderr, flush=True)
