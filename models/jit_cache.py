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
_blas_alone = False


def load_blas_alone() -> None:
    """For the command line's processes (replay/startup.py): numba's first kernel load checks
    that a BLAS is there by importing ``scipy.linalg.cython_blas``, and that import runs
    scipy.linalg's ``__init__`` (0.2 s: scipy's array-API layer and its LAPACK wrappers) in a
    command that may never use scipy.linalg (``decode``, ``inspect``). From now on the kernel
    modules load that extension module by itself first (its initialisation imports nothing of
    scipy.linalg), and numba finds it imported. A later ``import scipy.linalg`` runs its own
    ``__init__`` and uses this same module; only the attribute ``scipy.linalg.cython_blas`` is
    not set by it (``from scipy.linalg import cython_blas`` still works). Not done for a
    library user's process."""
    global _blas_alone
    _blas_alone = True


def _load_cython_blas() -> None:
    if "scipy.linalg" in sys.modules or "scipy.linalg.cython_blas" in sys.modules:
        return
    import importlib.machinery
    import importlib.util

    try:
        import scipy
    except ImportError:  # numba says what it needs
        return
    spec = importlib.machinery.PathFinder.find_spec("scipy.linalg.cython_blas",
                                                    [os.path.join(p, "linalg") for p in scipy.__path__])
    if spec is None or spec.loader is None:
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[spec.name]
        raise


def announce_compiling() -> None:
    """Install (once per process) the listener that prints MESSAGE at the first compilation
    (and, asked by ``load_blas_alone``, load the BLAS numba checks for)."""
    global _installed
    if _blas_alone:
        _load_cython_blas()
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
