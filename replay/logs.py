"""One way to open and analyze a log, used by every command that reads one (analyze, export,
view, batch, report, fit, decode, inspect, play, new --from, the live replay's recording):
``open_log`` finds its format once and returns a ``Log``, whose methods are the ways to read it
(``recording``, ``analysis``, ``inventory``, ``aligned_slices``, ``frame_batches``, ``messages``).

Which files describe a log: the rule, once
- The DBC and the channel map: a flag wins; else the log's manifest / MCAP metadata; else the
  defaults (a DBC beside the log, the sample rig's map).
- The tire and rig files: a command that names one log's files (``analyze``, ``export``,
  ``view``: ``flags_win=True``) takes the flags over what the log names; a command over many
  logs of many tires (``batch``, ``report``: ``flags_win=False``) takes each log's own files and
  uses the flags for the logs that name none.
- What reading noticed (damage, dropped or implausible samples) travels on the Recording
  (``Recording.notes``) into ``Analysis.warnings`` — never through process-global warning
  filters, so threads analyzing logs side by side keep theirs apart.

Long logs: read in the events' spans
- A CAN log of ``LONG_LOG_FRAMES`` frames or more (a BLF by its header's object count, another
  format by its size at ``TEXT_BYTES_PER_FRAME``; about a quarter of an hour of the sample rig)
  is read twice: a cheap pass over the drum, the brake and a reduced hub finds where its braking
  events can be (``analysis/event_spans.py``), and a second pass keeps only the frames in those
  spans (``decoders/spans.py``; a BLF: only the groups of containers holding them, from the first
  pass's survey): memory bounded by the spans, not the log; events, v* and times
  (from the whole log's t0) as a whole-log read gives them. ``LogOptions.read`` forces either
  way ("whole", "spans"; "auto" is the rule). Every command that opens a log by ``open_log``
  (analyze, export, view, batch, report, fit) follows it; shorter logs and MCAP are read whole.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ..decoders.notes import collecting
from ..decoders.formats import LogFormat
from ..decoders.recording import Recording, open_recording
from .analysis.analyze import DEFAULT_OPTIONS, Analysis, AnalysisOptions, analyze, resolve_parameters


@dataclass(frozen=True)
class LogOptions:
    """The files flags name for a log (tire, rig, DBC, channel map), whether the flags win over the
    log's own, the analysis options and how a long log is read."""
    tire: str | Path | None = None  # TIRE.toml
    rig: str | Path | None = None  # RIG.toml
    dbc: str | Path | None = None
    channels: str | Path | None = None  # channel map
    flags_win: bool = True  # the tire/rig flags over the log's own files (see the module doc)
    analysis: AnalysisOptions = DEFAULT_OPTIONS
    read: Literal["auto", "whole", "spans"] = "auto"  # a long log in its events' spans (module doc)


LONG_LOG_FRAMES = 2_000_000
TEXT_BYTES_PER_FRAME = 30  # a candump / ASC line, about (a frame count from the size alone)


def is_long(path: str | Path, fmt: LogFormat | None = None) -> bool:
    """The rule of the module doc: a log of a family read in spans (``LogFamily.read_in_spans``:
    CAN) of LONG_LOG_FRAMES frames or more, by the count its
    header declares where its format's record has one (``CanFormat.declared_frames``), else by its size."""
    from ..decoders.formats import format_of

    path = Path(path)
    if not path.is_file():
        return False
    fmt = fmt or format_of(path)
    if not fmt.record.read_in_spans:
        return False
    declared = None if fmt.gz else fmt.can.function("declared_frames")  # (a .blf.gz: its size, as text logs)
    if declared is not None:
        n = declared(path)
        return n is not None and n >= LONG_LOG_FRAMES
    return path.stat().st_size >= LONG_LOG_FRAMES * TEXT_BYTES_PER_FRAME


@dataclass(frozen=True)
class Log:
    """A log as ``open_log`` opens it: its path, its format (found once, from its name), the files
    the flags name, and one method per way a command reads it. Nothing is read until a method is
    called; each raises a ``RigReplayError`` subclass on a log that cannot be read that way, with
    what reading noticed before it on the exception (``decoders.notes.attached``)."""
    path: Path
    format: LogFormat
    opt: LogOptions = LogOptions()

    def recording(self) -> Recording:
        """The log as a Recording (decoders/recording.py), its notes on it; a long CAN log in its
        events' spans (module doc). The notes are the caller's to show (they are on the
        Recording, not passed on to an enclosing collector)."""
        opt, fmt = self.opt, self.format
        with collecting():  # keeps what open_recording passes on (notes.forward) from the CLI's own lines
            if opt.read == "spans" or (opt.read == "auto" and is_long(self.path, fmt)):
                from ..decoders.spans import open_spans
                from .analysis.event_spans import event_spans

                spans, survey = event_spans(self.path, dbc=opt.dbc, channels=opt.channels, opt=opt.analysis.events,
                                            fmt=fmt)
                return open_spans(self.path, spans, dbc=opt.dbc, channels=opt.channels, survey=survey, fmt=fmt)
            return open_recording(self.path, dbc=opt.dbc, channels=opt.channels, fmt=fmt)

    def analysis(self) -> Analysis:
        """The log analyzed, tire and rig resolved by the rule above (every missing file named first)."""
        check_named_inputs(self.path, self.opt, self.format)  # every missing file said at once, before the log is read
        return analyze_log(self.recording(), self.opt)

    def inventory(self, *, window_s: tuple[float, float] | None = None):
        """What the log holds, before any channel map (decoders/inventory.py: ``rigreplay inspect``)."""
        from ..decoders.inventory import inventory

        return inventory(self.path, dbc=self.opt.dbc, window_s=window_s, fmt=self.format)

    def aligned_slices(self):
        """The aligned recording a slice at a time, memory bounded (``rigreplay decode``)."""
        from ..decoders.recording import aligned_slices

        return aligned_slices(self.path, dbc=self.opt.dbc, channels=self.opt.channels, fmt=self.format)

    def frame_batches(self):
        """The raw CAN frames a batch at a time (``decode --table frames``); ``DecodeError`` for a
        log whose frames no reader gives (MCAP without CAN)."""
        from ..decoders.raw_log import frame_batches

        return frame_batches(self.path, fmt=self.format)

    def messages(self, *, loops: int = 1):
        """The log's CAN frames as python-can messages, in time order, ``loops`` times (``rigreplay play``)."""
        from .live.play import log_messages

        return log_messages(self.path, loops=loops, fmt=self.format)


def open_log(source: str | Path, opt: LogOptions = LogOptions()) -> Log:
    """The log at ``source`` (a local path: URLs are fetched by replay/remote.py before this) with
    the files ``opt`` names, for every command that reads one: its format found here, once
    (``UnsupportedFormatError`` for a name no reader takes); see ``Log`` for the ways to read it."""
    from ..decoders.formats import format_of

    path = Path(source)
    return Log(path, format_of(path), opt)


def analyze_log(source: str | Path | Recording, opt: LogOptions = LogOptions()) -> Analysis:
    """Open (unless given a Recording), resolve tire and rig by the rule above, analyze.

    Returns the Analysis with what reading noticed in ``warnings``; raises a ``RigReplayError``
    subclass (a log, a parameter file or a model that cannot be used)."""
    if not isinstance(source, Recording):
        return open_log(source, opt).analysis()
    rec = source
    tire, rig = resolve_parameters(rec, opt.tire, opt.rig, metadata_first=not opt.flags_win)
    return analyze(rec, tire, rig, opt.analysis)


def check_named_inputs(path: Path, opt: LogOptions, fmt: LogFormat | None = None) -> None:
    """Files named (the log, the flags) that do not exist, or a CAN log (its metadata in a manifest
    beside it, if any) for which neither the flags nor the manifest name a DBC, tire or rig file:
    one ``ReplayError`` listing all that are missing (not one round trip each). MCAP logs carry their metadata inside: the readers say what they lack."""
    from ..decoders.formats import format_of
    from ..decoders.recording import read_manifest
    from .errors import ReplayError
    from .remote import is_url

    named = {"the log": None if is_url(str(path)) else path, "--dbc": opt.dbc, "--tire": opt.tire, "--rig": opt.rig,
             "--channels": opt.channels}
    absent = [f"{what} {p}" for what, p in named.items() if p is not None and not Path(p).exists()]
    if len(absent) > 1:  # every file named and missing, at once (one alone: its reader's own error)
        raise ReplayError(str(path), f"{len(absent)} files named do not exist: " + "; ".join(absent))
    try:
        fmt = fmt or format_of(path)
        meta = read_manifest(path) if path.exists() else {}
    except Exception:  # noqa: BLE001 -- not a log this check knows: the readers say what it is
        return
    if not fmt.metadata_in_sidecar or not path.exists():  # (MCAP: the readers say what its metadata lacks)
        return
    missing = []
    if opt.dbc is None and not meta.get("dbc") and len(list(path.parent.glob("*.dbc"))) != 1:
        missing.append("a DBC (--dbc FILE, or one .dbc beside the log)")
    if opt.tire is None and not meta.get("tire_file"):
        missing.append("tire parameters (--tire FILE.toml)")
    if opt.rig is None and not meta.get("rig_file"):
        missing.append("rig parameters (--rig FILE.toml)")
    if len(missing) > 1:
        raise ReplayError(str(path), "needs " + ", ".join(missing[:-1]) + " and " + missing[-1]
                          + " (or a <log>.manifest.json naming them)")

