"""The channel map's roles of the live window, tick after tick: what ``recording.roles_of`` makes of
the decoded messages (the same candidate per role, unit, SI factor, cleaning and checks), its choice
worked out in full only when the messages the window holds samples of change. In between, the choice is kept —
which signal each role has, its factor, its source and channel info — and each tick only scales
and cleans the window's samples (``roles_of`` looked every candidate, unit and DBC range up again
on every tick, 20 times a second). A choice that depended on the data (a candidate passed over
because it held no value) is not kept: such a window is mapped in full every time."""
from __future__ import annotations

import dataclasses

from dataclasses import dataclass
from pathlib import Path

from ...decoders.align import clean
from ...decoders.channels import ChannelMap, si_factor
from ...decoders.recording import _check_roles, _Roles, _Signals, roles_of
from ...decoders.counters import frame_counter
from ...decoders.timebase import sample_times


@dataclass(frozen=True)
class _Choice:
    role: str
    message: str
    signal: str
    factor: float  # to SI, with the source's sign


@dataclass(frozen=True)
class _Kept:
    key: tuple[str, ...]  # the messages the window had samples of when it was made
    choices: tuple[_Choice, ...]
    sources: dict[str, str]
    channels: dict


class RoleMapping:
    """``roles(sig, key)``: ``roles_of(path, sig, cmap)``, the choice kept while ``key`` (the
    messages the window has samples of) stays the same."""

    def __init__(self, path: Path, cmap: ChannelMap):
        self.path, self.cmap = path, cmap
        # key -> the choice (None: not kept); a few keys: a short window may lack a slow message
        self.kept: dict[tuple[str, ...], _Kept | None] = {}

    def roles(self, sig: _Signals, key: tuple[str, ...]) -> _Roles:
        """The roles of the signals ``sig`` (as ``roles_of`` makes them), by the choice kept for ``key``
        when there is one that still fits, else worked out in full (and kept for ``key``)."""
        kept = self.kept.get(key)
        if kept is not None:
            got = self._by_choice(kept, sig)
            if got is not None:
                return got
        roles = roles_of(self.path, sig, self.cmap)
        if key not in self.kept:  # worked out once per key (a data-dependent choice is not tried again)
            if len(self.kept) >= 16:
                self.kept.clear()
            self.kept[key] = self._choice(sig, roles, key)
        return roles

    def _choice(self, sig: _Signals, roles: _Roles, key: tuple[str, ...]) -> _Kept | None:
        """What ``roles_of`` chose, when it is the first candidate the log offers for every role."""
        choices = []
        for role, cands in self.cmap.roles.items():
            src = next((c for c in cands if sig.get(c) is not None), None)
            if src is None:
                continue  # none offered: absent while the same messages are
            if role not in roles.series or not src.signal or roles.channels[role].source != src.describe():
                return None  # passed over for want of values, or not a CAN signal: not kept
            _, _, dbc_unit = sig.get(src)
            unit = src.unit if src.unit is not None else dbc_unit
            factor = si_factor(unit or "", role, f"{self.cmap.source}: {src.describe()}") * src.sign
            msg, name = src.signal.split(".", 1)
            choices.append(_Choice(role, msg, name, factor))
        return _Kept(key, tuple(choices), dict(roles.sources), dict(roles.channels))

    def _by_choice(self, kept: _Kept, sig: _Signals) -> _Roles | None:
        """The kept choice on this window's samples; None when a role has no value left after
        cleaning (the full mapping then looks at the next candidate)."""
        series = {}
        channels = dict(kept.channels)
        timed: dict = {}
        for c in kept.choices:
            table = sig.can[c.message]
            t, v = clean(table["t_s"], table[c.signal] * c.factor, c.role, self.path)
            if t.size == 0:
                return None
            k = frame_counter(table, sig.can_ranges.get(c.message, {}), t)  # the message's frame counter, if any
            t, jit = sample_times(timed, t, f"{self.path}: {c.role}", k)  # arrival stamps rebuilt, as roles_of does
            series[c.role] = (t, v)
            if c.role in channels:
                channels[c.role] = dataclasses.replace(channels[c.role], jitter=jit if jit.rebuilt else None)
        _check_roles(self.path, self.cmap, series, sig)
        inputs = tuple(dict.fromkeys([str(self.path), *sig.inputs, str(self.cmap.source)]))
        return _Roles(series, dict(kept.sources), sig.metadata, inputs, channels)
