"""The bus recorded while the session runs (``--record``), with python-can's own writers
(the one ``can.Logger`` picks for the final name's suffix): written under the final name with
``.part`` after it (``run.blf.part``: beside it, visible, not a log a batch would read) and
renamed when closed, so a file under its final name is always complete. Closing is what Ctrl-C,
SIGTERM and a failing bus all end in; only a SIGKILL (or a power cut) leaves the ``.part`` file,
holding what the writer had handed to the system (docs/live.md)."""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import OutputError

PART = ".part"


def part_path(final: Path) -> Path:
    """Where the recording is written until it is closed: ``run.blf`` -> ``run.blf.part`` (a user
    looking for the recording finds it; ``analyze run.blf`` meanwhile says where it is)."""
    return final.with_name(final.name + PART)


def _writer(final: Path, part: Path):
    """python-can's writer for ``final``'s suffix, writing to ``part`` (``can.Logger`` picks it by
    the file's own suffix, which ``.part`` would hide)."""
    from can.io.logger import MESSAGE_WRITERS

    return MESSAGE_WRITERS[final.suffix.lower()](str(part))


def check_record_path(path: str | Path) -> Path:
    """``OutputError`` for a suffix python-can writes no rig log for, or a folder / device name."""
    from ...decoders.formats import can_write_suffixes

    path = Path(path)
    # what --record writes: python-can's writers of the formats the registry offers for writing
    # (``CanFormat.written``: not its Printer, .txt, nor its SQLite writer, whose thread drops frames)
    suffixes = sorted(can_write_suffixes())
    if path.suffix.lower() not in suffixes:
        raise OutputError(str(path), f"--record writes {', '.join(suffixes)} (python-can's writers), "
                                     f"not {path.suffix or 'a file without a suffix'}")
    if path.exists() and not path.is_file():
        raise OutputError(str(path), "is not a regular file to write")
    return path


# python-can's writers read a channel name's trailing digits as its number (``channel2int``); the
# BLF writer packs it as an unsigned 16-bit field and fails on a larger one (a virtual bus named
# "rig-20261215"): such a frame is written on the writer's default channel instead
MAX_CHANNEL_NUMBER = 65534


def _listener(writer):
    import can
    from can.util import channel2int

    fits: dict = {}  # channel -> whether the writer can hold its number (a bus has one or a few channels)
    ok: set = set()  # the channels that fit: their frames go to the writer as they are
    write = writer.on_message_received

    class Channelled(can.Listener):
        """The writer, with channel numbers it cannot hold written as its default channel."""

        def on_message_received(self, msg) -> None:
            ch = msg.channel
            hashable = isinstance(ch, (str, int, type(None)))
            good = fits.get(ch) if hashable else None
            if good is None:
                number = channel2int(ch)
                good = number is None or 0 <= number <= MAX_CHANNEL_NUMBER
                if hashable:
                    fits[ch] = good
                    if good:
                        ok.add(ch)
            if not good:
                import copy

                msg = copy.copy(msg)
                msg.channel = None
            write(msg)

        def on_messages(self, msgs) -> None:
            """A batch of frames, in order (the session's direct read hands over each tick's at once):
            those on a channel seen to fit straight to the writer, no call of this wrapper per frame."""
            slow = self.on_message_received
            for msg in msgs:
                try:
                    hit = msg.channel in ok
                except TypeError:  # a channel that cannot be looked up (a list)
                    hit = False
                if hit:
                    write(msg)
                else:
                    slow(msg)

        def stop(self) -> None:
            writer.stop()

    return Channelled()


class Recorder:
    """python-can's writer for ``path`` (``listener``: what the session's reading hands every frame);
    ``manifest``: written beside the recording once it is closed (``<record>.manifest.json``: the
    tire, rig and DBC files the session used), so that ``analyze RECORD`` needs no flags."""

    def __init__(self, path: str | Path, *, manifest: dict | None = None):
        self.manifest = manifest
        self.path = check_record_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.part = part_path(self.path)
        try:
            self.writer = _writer(self.path, self.part)
        except (OSError, ValueError, ImportError) as exc:  # a folder not writable, asammdf missing for .mf4
            raise OutputError(str(self.path), f"cannot be written: {exc}") from None
        self.listener = _listener(self.writer)
        self.closed = False

    def close(self) -> Path:
        """Stop the writer (a BLF's header, an MF4's blocks are written now), flush to the disk and
        take the final name. Idempotent; returns the final path."""
        if self.closed:
            return self.path
        self.closed = True
        try:
            if not getattr(getattr(self.writer, "file", None), "closed", False):  # the Notifier's stop() stops it
                self.writer.stop()
        except (OSError, ValueError) as exc:
            raise OutputError(str(self.path), f"could not be closed ({exc}); what was written is in {self.part}") \
                from None
        fd = os.open(self.part, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(self.part, self.path)
        if self.manifest:

            from ...decoders.formats import manifest_path
            from ..atomic import atomic_path

            with atomic_path(manifest_path(self.path)) as tmp:
                from ..serialise import dumps

                tmp.write_text(dumps(self.manifest) + "\n")
        return self.path
