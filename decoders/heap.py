"""Give the C heap's free pages back to the system after a large decode. glibc keeps memory a
program frees inside its heap (to reuse it); after decoding a long log that is hundreds of MB of
freed batch arrays, which would count against the peak of everything that follows."""
from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _libc():
    name = ctypes.util.find_library("c")
    try:
        lib = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    return lib if lib is not None and hasattr(lib, "malloc_trim") else None


def release_free_heap() -> bool:
    """``malloc_trim(0)`` where the C library has it (glibc); False elsewhere (nothing to do)."""
    lib = _libc()
    return bool(lib.malloc_trim(0)) if lib is not None else False
