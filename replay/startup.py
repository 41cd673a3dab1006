"""What the command line sets up for its process before any command imports a numerical
library (``prepare``, first thing in ``cli.main``). Each measure leaves results unchanged and
applies to the CLI's processes only (and the worker processes they start): a library user's
process is left as its owner set it up. bench/bench_startup.py measures the effect.

- numba's kernels for a generic CPU, so shipped ones load anywhere (``portable_kernels``).
- OpenBLAS on one thread (``single_threaded_blas``).
- numpy's large arrays on ordinary pages (``no_huge_page_advice``).
- scipy's docstring tables skipped (``plain_scipy_docstrings``).
- scipy.signal without scipy.stats until it is used (``scipy_signal_without_stats``).
- numba's BLAS check without scipy.linalg's ``__init__`` (``models/jit_cache.load_blas_alone``).
- the libraries' own objects out of the cycle collector's walks (``frozen_library_imports``).
"""
from __future__ import annotations

import os
import sys
import types


def single_threaded_blas() -> None:
    """OpenBLAS on one thread, unless the user's environment says otherwise. The analysis does
    its linear algebra on matrices of a few rows (expm of the 5-state Jacobian at every sample
    after the lock, small least squares): handed to a thread pool each product costs more in
    waking threads than in arithmetic (the lock state's 250 expm: 0.4 s against 6 ms on a
    2-core machine; the sample log's analysis 4.7 -> 2.5 s); the results are the same (the
    threads split the output, not the sums). OpenBLAS reads this when numpy loads: set before
    any command imports numpy, and inherited by a batch's worker processes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def portable_kernels() -> None:
    """numba compiles for its generic x86-64 (or aarch64) CPU instead of this machine's model, so
    the kernels a wheel ships (``make wheel``: compiled when it is built) are the ones a run
    loads on any machine, not only on one with the builder's CPU (numba keys its cache on the CPU
    name and features). Measured on the sample log's export: 1.6-2.0 s either way (the kernels
    are scalar loops; the wider vector units bought nothing measurable). Read when numba loads:
    set before any command imports it; the user's own NUMBA_CPU_NAME wins."""
    os.environ.setdefault("NUMBA_CPU_NAME", "generic")


def no_huge_page_advice() -> None:
    """numpy asks Linux for transparent huge pages on every large array (``madvise``); where the
    kernel serves that advice by compacting memory and zeroing 2 MB pages on first touch, fresh
    memory costs several times more (measured on a 2-core VM: 800 MB of ``np.ones`` 2.9-3.9 s with
    the advice, 0.47-0.72 s without; copying into 800 MB of fresh memory 3.8-5.4 s against
    1.8-2.9 s). A decode streams through memory once, writing most of it once: the TLB savings
    the advice buys for repeated passes do not pay that back. numpy reads
    ``NUMPY_MADVISE_HUGEPAGE`` when it loads (its documented switch); the user's setting wins."""
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")


class _PlainDoc(dict):
    """Stands in for scipy's docstring parser in ``xp_capabilities``: the decorator appends its
    note to ``doc["Notes"]`` and keeps what follows the first line of ``str(doc)``: here the
    function's own docstring, unchanged."""

    def __init__(self, f, *_, **__):
        super().__init__(Notes=[])
        self._doc = getattr(f, "__doc__", None) or ""

    def __str__(self) -> str:
        return "\n" + self._doc


class _AroundImport:
    """A one-shot import hook: the module ``target`` is executed inside ``around(run, module)``
    (which calls ``run(module)``), found and loaded as it would be otherwise."""

    def __init__(self, target: str, around):
        self.target, self.around = target, around

    def find_spec(self, name, path=None, target=None):
        if name != self.target:
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)  # by the finders after this one
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run, around = loader.exec_module, self.around
        loader.exec_module = lambda module: around(run, module)
        return spec


def _hook(target: str, around) -> None:
    if target not in sys.modules and not any(getattr(f, "target", None) == target for f in sys.meta_path):
        sys.meta_path.insert(0, _AroundImport(target, around))


def _plain_doc_parser(run, module) -> None:
    run(module)
    if hasattr(module, "FunctionDoc") and hasattr(module, "xp_capabilities"):
        module.FunctionDoc = _PlainDoc  # nothing else in that module uses the parser


def plain_scipy_docstrings() -> None:
    """scipy (1.15 on) parses and rewrites the docstring of every function it marks with
    ``xp_capabilities`` as its modules are imported, to add a table of the array libraries each
    supports: about 800 docstrings for scipy.signal and scipy.optimize, a third of a second of an
    analysis's start, for text a command-line process never shows. Here they keep their own
    text (``scipy._lib._array_api``'s parser is ``_PlainDoc``). Where scipy is imported already,
    or has no such step, nothing changes."""
    _hook("scipy._lib._array_api", _plain_doc_parser)


class _StatsOnDemand(types.ModuleType):
    """``scipy.stats`` while scipy.signal's peak finding is imported: its ``scoreatpercentile``
    (all that module takes from scipy.stats, for ``find_peaks_cwt``) imports the real scipy.stats
    when called; any other name imports it at once (so a scipy that wants more gets it)."""

    def __getattr__(self, name):
        if name.startswith("__"):  # the import system's questions (__path__, __spec__ ...): not a package
            raise AttributeError(name)
        return getattr(_real_stats(), name)


def _real_stats():
    import importlib

    if isinstance(sys.modules.get("scipy.stats"), _StatsOnDemand):
        del sys.modules["scipy.stats"]
    return importlib.import_module("scipy.stats")


def _scoreatpercentile(*args, **kwargs):
    """scipy.stats.scoreatpercentile, imported on the first call."""
    return _real_stats().scoreatpercentile(*args, **kwargs)


def _stats_on_demand(run, module) -> None:
    placeholder = None
    if "scipy.stats" not in sys.modules:
        placeholder = _StatsOnDemand("scipy.stats")
        placeholder.scoreatpercentile = _scoreatpercentile
        sys.modules["scipy.stats"] = placeholder
    try:
        run(module)
    finally:
        if placeholder is not None and sys.modules.get("scipy.stats") is placeholder:
            del sys.modules["scipy.stats"]


def scipy_signal_without_stats() -> None:
    """scipy.signal imports scipy.stats whole (0.2 s: every distribution) for one function of its
    peak finding, ``find_peaks_cwt``, which rigreplay never calls: that function gets it when
    it runs (``_StatsOnDemand``). Nothing changes where scipy.stats is imported already."""
    _hook("scipy.signal._peak_finding", _stats_on_demand)


# the libraries whose import makes most of a command's long-lived objects
HEAVY_IMPORTS = ("numba", "polars", "scipy.optimize", "scipy.signal", "scipy.linalg", "cantools", "can",
                 "rerun", "matplotlib.pyplot", "pyarrow")


def _frozen(run, module) -> None:
    import gc

    was = gc.isenabled()
    gc.disable()
    try:
        run(module)
    finally:
        gc.freeze()
        if was:
            gc.enable()


def frozen_library_imports() -> None:
    """Python's cycle collector walks every tracked object at each full collection: importing
    numba, polars, scipy, rerun ... makes some hundreds of thousands, which live as long as the
    process, and their imports triggered several such collections (together ~0.1 s of an
    ``analyze``, ~0.25 s of an ``export``). Each of ``HEAVY_IMPORTS`` is imported without
    collections and its objects (and all before) are then frozen (``gc.freeze``): they are never
    walked again. What the command makes later is collected as ever; a frozen object is still
    freed when nothing refers to it, only a cycle among them would stay (module state: never freed anyway)."""
    for name in HEAVY_IMPORTS:
        _hook(name, _frozen)


def prepare() -> None:
    """Sets up the process before any numerical library is imported: every measure of the module doc."""
    portable_kernels()
    single_threaded_blas()
    no_huge_page_advice()
    from ..models.jit_cache import load_blas_alone

    frozen_library_imports()
    plain_scipy_docstrings()
    scipy_signal_without_stats()
    load_blas_alone()
