"""cantools' database parser without the rest of cantools.

``import cantools`` runs its package ``__init__``, which imports ``cantools.tester`` and with it
python-can whole (its MF4 support imports asammdf, which imports pandas): most of a second of
every CAN command's start, for a parser that needs none of it. Reading a DBC needs only
``cantools.database``; a submodule cannot be imported without its package's ``__init__``
running first, so here the package is put in ``sys.modules`` unexecuted for as long as
``cantools.database`` is imported, and taken out again: a later ``import cantools`` (the
simulator's writer, a test) runs the real ``__init__``, which finds the submodules loaded and
uses those same modules (one ``Database`` class, one ``ParseError``).
"""
from __future__ import annotations

import sys
import threading

_LOCK = threading.Lock()


def cantools_database():
    """The ``cantools.database`` module (``load_string``, ``load_file``, ``Database``)."""
    loaded = sys.modules.get("cantools.database")
    if loaded is not None:
        return loaded
    import importlib
    import importlib.util

    with _LOCK:
        if "cantools" in sys.modules:  # the whole of cantools is there already
            return importlib.import_module("cantools.database")
        spec = importlib.util.find_spec("cantools")
        sys.modules["cantools"] = importlib.util.module_from_spec(spec)  # its __init__ not run
        try:
            return importlib.import_module("cantools.database")
        finally:
            del sys.modules["cantools"]
