"""What the command line sets up for its process before any command imports a numerical
library (``prepare``, first thing in ``cli.main``). Each measure leaves results unchanged and
applies to the CLI's processes only (and the worker processes they start): a library user's
process is left as its owner set it up. bench/bench_startup.py measures the effect.

- OpenBLAS on one thread (``single_threaded_blas``).
- scipy's docstring tables skipped (``plain_scipy_docstrings``).
- numba's BLAS check without scipy.linalg's ``__init__`` (``models/jit_cache.load_blas_alone``).
"""
from __future__ import annotations

import os
import sys


def single_threaded_blas() -> None:
    """OpenBLAS on one thread, unless the user's environment says otherwise. The analysis does
    its linear algebra on matrices of a few rows (expm of the 5-state Jacobian at every sample
    after the lock, small least squares): handed to a thread pool each product costs more in
    waking threads than in arithmetic (the lock state's 250 expm: 0.4 s against 6 ms on a
    2-core machine; the sample log's analysis 4.7 -> 2.5 s); the results are the same (the
    threads split the output, not the sums). OpenBLAS reads this when numpy loads: set before
    any command imports numpy, and inherited by a batch's worker processes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


class _PlainDoc(dict):
    """Stands in for scipy's docstring parser in ``xp_capabilities``: the decorator appends its
    note to ``doc["Notes"]`` and keeps what follows the first line of ``str(doc)``: here the
    function's own docstring, unchanged."""

    def __init__(self, f, *_, **__):
        super().__init__(Notes=[])
        self._doc = getattr(f, "__doc__", None) or ""

    def __str__(self) -> str:
        return "\n" + self._doc


class _AfterArrayApi:
    """A one-shot import hook: once ``scipy._lib._array_api`` has run, its ``FunctionDoc`` is
    ``_PlainDoc`` (nothing else in that module uses the parser)."""

    TARGET = "scipy._lib._array_api"

    def find_spec(self, name, path=None, target=None):
        if name != self.TARGET:
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)  # by the finders after this one
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run = loader.exec_module

        def exec_module(module):
            run(module)
            if hasattr(module, "FunctionDoc") and hasattr(module, "xp_capabilities"):
                module.FunctionDoc = _PlainDoc

        loader.exec_module = exec_module
        return spec


def plain_scipy_docstrings() -> None:
    """scipy (1.15 on) parses and rewrites the docstring of every function it marks with
    ``xp_capabilities`` as its modules are imported, to add a table of the array libraries each
    supports: about 800 docstrings for scipy.signal (which imports scipy.stats) and
    scipy.optimize, a third of a second of an analysis's start, for text a command-line process
    never shows. Here they keep their own text. Where scipy is imported already, or has no such
    step, nothing changes."""
    if "scipy._lib._array_api" not in sys.modules and not any(isinstance(f, _AfterArrayApi) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterArrayApi())


def prepare() -> None:
    from ..models.jit_cache import load_blas_alone

    single_threaded_blas()
    plain_scipy_docstrings()
    load_blas_alone()
