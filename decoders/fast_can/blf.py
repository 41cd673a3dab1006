"""Vector BLF: the container stream decompressed (in threads) and parsed by a compiled kernel, a
group of containers at a time (``blf_containers.GROUP_BYTES``): the frames come in batches, so
memory stays bounded whatever the log's length. An object cut by a group's end is carried over
to the next group."""
from __future__ import annotations

import dataclasses
import mmap
from decimal import Decimal
from pathlib import Path

import numpy as np

from .blf_containers import FILE_HEADER, RESERVE, DirectGroup, concat, containers, groups, inflate, systemtime_s
from .blf_containers import GroupIndex, GroupPlan, GroupStart
from .blf_objects import _parse_blf
from .common import (_DLC2LEN, BROKEN, FALLBACK, OK, RawFrames, _finish, _int_channels, _join, _no_big_ticks,
                     concat_frames, no_columns, plausible_frames)


CARRY_LIMIT = 1 << 20  # no frame object is this long: a carried "object" this size has a corrupt size


def _parse_stream(stream: np.ndarray, start: float, parts: list, resync: list, at: int) -> tuple[int, int]:
    """The compiled parser over one stretch of the decompressed stream; where the stretch breaks
    (objects cut in two by a lost container, garbage from a damaged one) it resumes at the next
    ``LOBJ``. Appends each run's (n, columns, big ticks) to ``parts`` and the byte offsets (from
    ``at``) where it resynchronised to ``resync``; returns the last run's status and the offset in
    ``stream`` where parsing stopped (an object the stretch's end cuts begins there)."""
    off = 0
    while True:
        status, broke, n, stop, cols, bigs = _parse_blf(stream[off:], start, _DLC2LEN)
        parts.append((n, cols, bigs))
        if status != BROKEN:
            return status, off + stop
        nxt = bytes(stream[off + broke + 1:]).find(b"LOBJ")
        if nxt < 0:
            return OK, stream.size
        resync.append(at + off + broke)
        off += broke + 1 + nxt


class _BlfStream:
    """The frames of one BLF file, a group of containers at a time (see the module doc)."""

    def __init__(self, raw, head, bodies: list, skipped: list, outer_broken, group_bytes: int, *,
                 index: GroupIndex | None = None, plan: GroupPlan | None = None):
        self.raw_size, self.head, self.index, self.plan = len(raw), head, index, plan
        self.damaged_before = False  # a plan's read: damage was found before its group (in the first read)
        self.mapped, self.released = (raw, 0) if isinstance(raw, mmap.mmap) else (None, 0)
        if self.mapped is not None and len(raw):  # the scan for containers read every page
            raw.madvise(mmap.MADV_DONTNEED)
        self.start, self.stop = systemtime_s(head[14:22]), systemtime_s(head[22:30])
        self.groups = list(groups(bodies, group_bytes))
        self.skipped, self.outer_broken = skipped, outer_broken
        self.bad_zlib, self.resync, self.bad_sizes, self.implausible = [], [], [], 0
        self.carry, self.carry_at, self.at = np.zeros(0, np.uint8), 0, 0  # stream offsets
        self.buffer = np.zeros(0, np.uint8)

    def _stretches(self, parts, group):
        """(stream offset, array, is the group's trailing intact run) of each stretch of a group,
        in order: runs of intact containers joined (the first after the object carried over), each
        damaged container on its own (its garbage must not swallow the intact containers after it).
        A generator: each stretch is parsed before the next is built, so runs share one buffer."""
        run, run_at = ([self.carry], self.carry_at) if self.carry.size else ([], self.at)  # no carry: the group's start
        self.carry = np.zeros(0, np.uint8)
        fresh = True  # the run holds only the carried bytes so far
        for i, (data, damaged) in enumerate(parts):
            parts[i] = None  # each container's data lives on only in its stretch
            if damaged:
                self.bad_zlib.append(group[i][2])
                if run and not fresh:
                    yield run_at, self._joined(run), False
                # (a writeable copy: the parser's one compiled signature; a read-only view of the bytes
                # was a second one, compiled for ~10 s the first time a damaged BLF was read)
                yield self.at, np.frombuffer(data or b"", np.uint8).copy(), False
                self.at += len(data or b"")
                run, run_at, fresh = [], self.at, True
            elif data:
                run.append(data)
                self.at += len(data)
                fresh = False
        if run and not fresh:
            yield run_at, self._joined(run), True

    def _joined(self, run: list) -> np.ndarray:
        """A run's containers in one array, in a buffer kept from group to group (fresh memory is
        what costs: a 10 M-frame log would otherwise page in half a gigabyte, 32 MB at a time)."""
        size = sum(len(x) for x in run)
        if self.buffer.size < size:
            self.buffer = np.empty(int(size * 1.25), np.uint8)
        return concat(run, out=self.buffer[:size])

    def _direct(self, got: DirectGroup):
        """The one stretch of an intact group inflated in place (``DirectGroup``): the carried-over
        object put before it in its buffer (the run ``_stretches`` would join), or None when that
        object is longer than the room kept for it."""
        c = self.carry.size
        if c > RESERVE:
            return None
        got.buffer[RESERVE - c:RESERVE] = self.carry
        run_at = self.carry_at if c else self.at
        self.carry = np.zeros(0, np.uint8)
        self.at += got.size
        return [(run_at, got.buffer[RESERVE - c:RESERVE + got.size], True)]

    def _group(self, group, parts):
        """Parse one group (its inflated ``parts``, or a ``DirectGroup``): (status, n, columns, big
        ticks); keeps the cut tail for the next group."""
        runs, status = [], OK
        stretches = self._direct(parts) if isinstance(parts, DirectGroup) else None
        if stretches is None:
            stretches = self._stretches(parts.parts() if isinstance(parts, DirectGroup) else parts, group)
        for at, chunk, trailing in stretches:
            status, stop = _parse_stream(chunk, self.start, runs, self.resync, at)
            if status == FALLBACK:
                return status, 0, None, None
            if trailing and stop < chunk.size:
                self._carry_over(chunk[stop:].copy(), at + stop)
        if not runs:
            runs.append((0, no_columns(), _no_big_ticks()))
        n, cols, bigs = runs[0] if len(runs) == 1 else _join(runs)
        return status, n, cols, bigs

    def _carry_over(self, tail: np.ndarray, at: int) -> None:
        if tail.size > CARRY_LIMIT:  # a corrupt size, not an object: resume at the next one
            nxt = bytes(tail[1:]).find(b"LOBJ")
            self.bad_sizes.append(at)
            tail, at = (tail[1 + nxt:], at + 1 + nxt) if nxt >= 0 else (tail[:0], at + tail.size)
        self.carry, self.carry_at = tail, at

    def _frames(self, n, cols, bigs, *, last: bool) -> RawFrames:
        ticks, big_at, ten_us = bigs
        for tick, i, ten in zip(ticks.tolist(), big_at.tolist(), ten_us.tolist(), strict=True):
            cols[0][i] = float(Decimal(tick) * (Decimal("1e-5") if ten else Decimal("1e-9"))) + self.start
        codes, names = _int_channels(cols[1][:n])
        frames = _finish(n, cols, codes, names)
        if self._damaged():
            frames, dropped = plausible_frames(frames, self.start, self.stop)
            self.implausible += dropped
        # a plan's read says no damage: the read of the whole file (its index) said it all
        return dataclasses.replace(frames, incomplete=self._damage() if last and self.plan is None else None,
                                   expected_frames=self.head[12] or None)  # the header's object count

    def _damaged(self) -> bool:
        return self.damaged_before or bool(self.skipped or self.bad_zlib or self.resync or self.bad_sizes)

    def _start(self, k: int) -> GroupStart:
        """What the k-th group read starts from (a plan's: set from it; the whole read's: recorded)."""
        if self.plan is not None:
            got = self.plan.starts[k]
            self.carry, self.carry_at, self.at = np.frombuffer(got.carry, np.uint8).copy(), got.carry_at, got.at
            self.damaged_before = got.damaged
        return GroupStart(self.carry.tobytes(), self.carry_at, self.at, self._damaged())

    def _release(self, group) -> None:
        """Let the pages of a memory-mapped file's inflated containers go (they are read again
        from the page cache should anything touch them): the file is not held in memory."""
        if self.mapped is None or not group:
            return
        end = group[-1][2] // mmap.PAGESIZE * mmap.PAGESIZE
        if end > self.released:
            self.mapped.madvise(mmap.MADV_DONTNEED, self.released, end - self.released)
            self.released = end

    def _damage(self) -> str | None:
        damage = [f"damaged object header at byte {b} of the file (read up to the next object)" for b in self.skipped]
        damage += [f"corrupt container ending at byte {b} of the file (skipped)" for b in self.bad_zlib]
        damage += [f"broken object at byte {b} of the decompressed stream (skipped to the next object)"
                   for b in self.resync]
        damage += [f"object with an impossible size at byte {b} of the decompressed stream (skipped to the next "
                   "object)" for b in self.bad_sizes]
        if self.outer_broken is not None:
            damage.append(f"unreadable object at byte {self.outer_broken} of the file")
        elif self.head[10] > self.raw_size:
            damage.append(f"the header declares {self.head[10]} bytes but the file has {self.raw_size}")
        elif self.head[12] == 0 and self.head[10] < self.raw_size:  # python-can fills both in as it closes
            damage.append(f"the header was never completed (it declares {self.head[10]} bytes of {self.raw_size} and "
                          "no objects): the writer did not close the log, whose last container may be missing")
        if self.implausible:
            damage.append(f"{self.implausible} frames with timestamps outside the file's start and stop dropped")
        return "; ".join(damage) or None

    def batches(self):
        """None when python-can must read this file (decided on the first group), else an iterator
        of RawFrames; the last batch's ``incomplete`` says why the log breaks off, if it does."""
        from concurrent.futures import ThreadPoolExecutor

        pool = ThreadPoolExecutor()
        todo = (self.groups if self.plan is None else [self.groups[i] for i in self.plan.groups]) or [[]]
        buffers = [None, None]  # a group inflates into one while the group before is parsed from the other

        def start(k):  # group k starts inflating, in the threads
            direct = DirectGroup.start(todo[k], pool, buffers[k % 2])
            if direct is None:
                return inflate(todo[k], pool)
            buffers[k % 2] = direct.buffer
            return direct

        pending = start(0)

        def parse(k):  # group k, the next one inflating meanwhile
            nonlocal pending
            parts = pending if isinstance(pending, DirectGroup) and pending.intact() else \
                pending.parts() if isinstance(pending, DirectGroup) else list(pending)
            self._release(todo[k])
            pending = start(k + 1) if k + 1 < len(todo) else []
            starts.append(self._start(k))
            return self._group(todo[k], parts)

        starts: list[GroupStart] = []
        # the parser's first load (numba's start-up in a process: a quarter of a second) while the
        # first group inflates in the threads
        _parse_blf(np.zeros(0, np.uint8), self.start, _DLC2LEN)
        status, n, cols, bigs = parse(0)
        if status == FALLBACK or (len(todo) == 1 and n == 0 and self.outer_broken is not None):
            pool.shutdown()
            return None

        def rest():
            nonlocal status, n, cols, bigs
            try:
                for k in range(len(todo)):
                    if k:
                        todo[k - 1] = None
                        status, n, cols, bigs = parse(k)
                        if status == FALLBACK:  # impossible sizes past the first group: the rest is unreadable
                            self.bad_sizes.append(self.at)
                            yield self._frames(0, no_columns(), _no_big_ticks(), last=True)
                            return
                    frames = self._frames(n, cols, bigs, last=k == len(todo) - 1)
                    if self.index is not None:
                        self.index.add(starts[k], frames.t_s)
                    cols = bigs = None
                    yield frames
                if self.index is not None:
                    self.index.complete = True
            finally:
                pool.shutdown()
        return rest()


def blf_batches(raw, path: Path, *, group_bytes: int | None = None, index: GroupIndex | None = None,
                plan: GroupPlan | None = None):
    """The frames of a BLF file's bytes in batches (``_BlfStream.batches``) of containers of
    ``group_bytes`` stored bytes (default ``blf_containers.GROUP_BYTES``), None for a file only
    python-can's reader handles. ``index``: filled with where each group's frames lie (its
    ``group_bytes`` is the group size); ``plan``: only its groups are read (``blf_containers.py``)."""
    from . import blf_containers

    group_bytes = blf_containers.GROUP_BYTES if group_bytes is None else group_bytes
    group_bytes = next((x.group_bytes for x in (index, plan) if x is not None), group_bytes)
    if len(raw) < FILE_HEADER.size:
        return None
    head = FILE_HEADER.unpack_from(raw)
    if head[0] != b"LOGG":
        return None
    found = containers(raw, head[1])
    if found is None:
        return None
    bodies, skipped, outer_broken = found
    return _BlfStream(raw, head, bodies, skipped, outer_broken, group_bytes, index=index, plan=plan).batches()


def _blf(raw, path: Path) -> RawFrames | None:
    """All frames of a BLF file's bytes at once."""
    it = blf_batches(raw, path)
    return None if it is None else concat_frames(list(it))
