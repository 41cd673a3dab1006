"""An iterator's next items made ahead in a background thread: a log's frame batches are parsed
(compiled code, without the GIL) while the previous batch's signals are decoded."""
from __future__ import annotations

import contextvars
import queue
import threading
from collections.abc import Iterable, Iterator

_DONE = object()


def prefetch(items: Iterable, *, depth: int = 2) -> Iterator:
    """The items of ``items`` in order, produced up to ``depth`` ahead by a thread; an exception
    the producer raises is raised here, and stopping early stops the producer."""
    q: queue.Queue = queue.Queue(depth)
    stop = threading.Event()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                q.put(entry, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for x in items:
                if not put((True, x)):
                    return
            put((True, _DONE))
        except BaseException as exc:  # handed to the consumer, raised there  # noqa: BLE001
            put((False, exc))

    # the producer runs in this caller's context: the notes it makes go to the caller's collector
    ctx = contextvars.copy_context()
    thread = threading.Thread(target=ctx.run, args=(produce,), name="rigreplay-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            ok, x = q.get()
            if not ok:
                raise x
            if x is _DONE:
                return
            yield x
    finally:
        stop.set()
        thread.join()
