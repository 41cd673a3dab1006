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


def user_cache_dir() -> str:
    """Where kernels are cached when the package's own folders are read-only:
    ``$XDG_CACHE_HOME/rigreplay/numba`` (``~/.cache/rigreplay/numba`` by default)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "rigreplay", "numba")


def _writable(path: str) -> bool:
    import tempfile

    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _locators():
    """Two cache locators after numba's own (numba tries them in order, the first that can
    write wins):

    - ``Shipped``: a wheel built by ``make wheel`` carries its kernels in each package's
      ``__pycache__`` (``*.nbi``/``*.nbc``, compiled for numba's generic CPU: replay/startup.py).
      Where that folder is writable numba's in-tree locator reads them where they are; where it
      is not (a system or read-only install) this one seeds the user's cache folder with the
      module's shipped files and caches there, so the first run still loads instead of compiling.
    - ``Scratch``: the last resort, a per-user folder in the temporary directory, where neither
      the package nor a user cache folder can be written (instead of numba's "no locator
      available" error).

    numba stamps each index with its source file's content hash, so files seeded from another
    path are used exactly when the source is the same."""
    import shutil
    import tempfile

    from numba.core import caching

    class Shipped(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):  # numba >= 0.59 names
        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = os.path.join(user_cache_dir(), self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            shipped = os.path.join(os.path.dirname(py_file), "__pycache__")
            if not os.path.isdir(shipped) or _writable(shipped):
                return None  # nothing shipped, or numba's in-tree locator uses it in place
            self = super().from_function(py_func, py_file)
            if self is not None:
                self.seed(shipped)
            return self

        def seed(self, shipped: str) -> None:
            """Copy this module's shipped files that the user's cache lacks or has older."""
            stem = os.path.splitext(os.path.basename(self._py_file))[0] + "."
            for name in os.listdir(shipped):
                if not (name.startswith(stem) and name.endswith((".nbi", ".nbc"))):
                    continue
                src, dst = os.path.join(shipped, name), os.path.join(self._cache_path, name)
                try:
                    if not os.path.exists(dst) or os.stat(src).st_mtime > os.stat(dst).st_mtime:
                        shutil.copy2(src, dst)
                except OSError:
                    continue  # a file not copied is compiled, not an error

    class Scratch(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            uid = os.getuid() if hasattr(os, "getuid") else "user"
            self._cache_path = os.path.join(tempfile.gettempdir(), f"rigreplay-numba-{uid}",
                                            self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

    return Shipped, Scratch


def install_locators() -> None:
    """Add ``_locators()`` to numba's list (once): ``Shipped`` after the in-tree locator,
    ``Scratch`` last."""
    from numba.core import caching

    classes = getattr(getattr(caching, "_CacheImpl", None) or getattr(caching, "CacheImpl", None),
                      "_locator_classes", None)
    in_tree = [i for i, c in enumerate(classes or []) if c.__name__.lstrip("_") == "InTreeCacheLocator"]
    if not in_tree or any(c.__qualname__.startswith("_locators.") for c in classes):
        return  # a numba whose caching is laid out otherwise keeps its own locators; or done already
    try:
        shipped, scratch = _locators()
    except AttributeError:  # numba's private base classes renamed: its own locators only
        return
    classes.insert(in_tree[0] + 1, shipped)
    classes.append(scratch)


def announce_compiling() -> None:
    """Install (once per process) the listener that prints MESSAGE at the first compilation
    and the cache locators of ``install_locators`` (and, asked by ``load_blas_alone``, load
    the BLAS numba checks for)."""
    global _installed
    if _blas_alone:
        _load_cython_blas()
    if _installed:
        return
    _installed = True
    install_locators()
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
