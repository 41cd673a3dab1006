"""The kernel cache's locators (models/jit_cache.py): a read-only install loads the kernels its
wheel shipped (seeded into the user's cache folder), and where nothing but the temporary folder
can be written a kernel is still cached, never "no locator available". Each case runs in a
fresh interpreter on a small module of its own, and reads numba's own hit/miss counters."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

MODULE = """
from rigreplay.models.jit_cache import announce_compiling
from numba import njit
announce_compiling()

@njit(cache=True)
def add_one(x):
    return x + 1
"""

RUN = """
import json, sys
sys.path.insert(0, {pkg!r})
{prelude}
import kmod
assert kmod.add_one(41) == 42
s = kmod.add_one.stats
print(json.dumps({{"hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values()),
                  "path": kmod.add_one._cache._cache_path}}))
"""

READ_ONLY = """
import os
from numba.core import caching
from rigreplay.models import jit_cache
shipped = os.path.join({pkg!r}, "__pycache__")
InTree = getattr(caching, "InTreeCacheLocator", None) or caching._InTreeCacheLocator  # (numba < 0.62)
in_tree = InTree.from_function.__func__
InTree.from_function = classmethod(   # the package's folder as a read-only install's
    lambda cls, f, path: None if path.startswith({pkg!r}) else in_tree(cls, f, path))
jit_cache._writable = lambda p: not p.startswith(shipped) and os.access(p, os.W_OK)
"""


def _run(tmp_path, *, env: dict, prelude: str = "") -> dict:
    pkg = str(tmp_path / "pkg")
    code = RUN.format(pkg=pkg, prelude=textwrap.dedent(prelude).format(pkg=pkg))
    base = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**base, **env},
                         cwd=tmp_path, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def _module(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "kmod.py").write_text(MODULE)
    return pkg


@pytest.mark.slow
def test_a_read_only_install_loads_the_shipped_kernels_from_the_user_cache(tmp_path):
    pkg = _module(tmp_path)
    xdg = tmp_path / "xdg"
    built = _run(tmp_path, env={"XDG_CACHE_HOME": str(xdg)})  # as `make wheel`: compiled into the package
    assert built["misses"] == 1 and built["path"] == str(pkg / "__pycache__")
    shipped = sorted(p.name for p in (pkg / "__pycache__").iterdir() if p.suffix in (".nbi", ".nbc"))
    assert shipped
    first = _run(tmp_path, env={"XDG_CACHE_HOME": str(xdg)}, prelude=READ_ONLY)
    assert first["hits"] == 1 and first["misses"] == 0  # loaded, not compiled
    assert first["path"].startswith(str(xdg / "rigreplay" / "numba"))
    assert sorted(p for p in os.listdir(first["path"]) if p.endswith((".nbi", ".nbc"))) == shipped


@pytest.mark.slow
def test_a_changed_source_is_compiled_again_not_loaded_stale(tmp_path):
    pkg = _module(tmp_path)
    xdg = tmp_path / "xdg"
    _run(tmp_path, env={"XDG_CACHE_HOME": str(xdg)})
    (pkg / "kmod.py").write_text(MODULE.replace("x + 1", "1 + x"))  # same result, other source
    again = _run(tmp_path, env={"XDG_CACHE_HOME": str(xdg)}, prelude=READ_ONLY)
    assert again["misses"] == 1 and again["hits"] == 0


@pytest.mark.slow
def test_nothing_writable_but_the_temporary_folder_still_caches(tmp_path):
    pkg = _module(tmp_path)
    (pkg / "__pycache__").write_text("a file where the cache folder would be")  # the package: not writable
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {"XDG_CACHE_HOME": str(blocked / "cache"), "HOME": str(blocked), "TMPDIR": str(scratch),
           "PYTHONDONTWRITEBYTECODE": "1"}
    first = _run(tmp_path, env=env)
    assert first["misses"] == 1 and first["path"].startswith(str(scratch / "rigreplay-numba-"))
    second = _run(tmp_path, env=env)
    assert second["hits"] == 1 and second["misses"] == 0
