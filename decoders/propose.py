"""A channel map proposed from what a log's signals do (``rigreplay inspect --propose-map``): each role of
``channels.ROLES`` recognised by its behaviour in a braking test (``RECOGNISERS``, in order; a signal
serves one role; a name that says the role adds a little, ``NAME_HINTS``); ring or hub, three clues
weighed. Units: the DBC's (an MCAP field's: its name's last word, ``UNIT_WORDS``) when
``channels.UNITS`` knows it, else inferred and written in the map. docs/channels.md has the rules."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .channels import UNITS
from .inventory import Inventory, SignalInfo

R_RANGE_M = (0.15, 0.6)
MODE_BAND_HZ = (5.0, 40.0)
AMBIGUOUS_BELOW = 0.5
MIN_SCORE = 0.15  # a candidate scoring less is not proposed at all
NAME_HINTS = {"dyno_speed_mps": ("drum", "dyno", "roller", "road"), "wheel_speed_radps": ("hub", "wheel", "whl"),
              "ring_speed_radps": ("ring", "belt", "tread"), "normal_load_n": ("load", "fz", "force"),
              "brake_torque_nm": ("torq", "trq"), "brake_pressure_pa": ("press", "bar", "prs"),
              "ring_twist_rad": ("twist", "defl"), "test_phase": ("phase", "state", "step")}
UNIT_WORDS = {"mps": "m/s", "kph": "km/h", "kmh": "km/h", "radps": "rad/s", "rpm": "rpm", "n": "N", "kn": "kN",
              "nm": "Nm", "pa": "Pa", "kpa": "kPa", "bar": "bar", "rad": "rad", "deg": "deg", "mrad": "mrad"}
PRESSURE_SIZES = ((3.0, "MPa"), (300.0, "bar"), (3e5, "kPa"), (math.inf, "Pa"))  # plateau below -> unit (5-250 bar)


@dataclass(frozen=True)
class Candidate:
    """A signal for a role, ``key`` "Message.Signal" or "topic field"; ``unit`` to write (None: the DBC's)."""
    key: str
    owner: str
    name: str
    mcap: bool
    score: float
    evidence: str
    unit: str | None = None
    sign: float = 1.0
    value_si: float | None = None


@dataclass(frozen=True)
class RoleProposal:
    """One role's pick: the candidate chosen (None: none fits), how sure, whether a close second exists."""
    role: str
    chosen: Candidate | None
    confidence: float
    ambiguous: bool
    candidates: tuple[Candidate, ...] = ()  # the best few, the chosen first


@dataclass(frozen=True)
class Proposal:
    """The roles, and the test as they show it (s from the log's start; R = drum / wheel while rolling)."""
    roles: tuple[RoleProposal, ...]
    t_lock_s: float | None = None
    radius_m: float | None = None
    test_window_s: tuple[float, float] | None = None  # the drum's fall, 2 s before to 1 s after


@dataclass(frozen=True)
class _Sig:
    info: SignalInfo
    unit: str | None  # a unit UNITS knows (the DBC's, an MCAP field name's); None: to infer
    kind: str  # _kind
    t: np.ndarray

    def x(self, unit: str | None = None) -> np.ndarray:  # the trace in SI when read in ``unit``; as logged: None
        return self.info.trace.mean * (UNITS[unit][1] if unit is not None else 1.0)

    def candidate(self, role: str, score: float, evidence: str, *, unit: str | None = None, sign: float = 1.0,
                  value_si: float | None = None) -> Candidate:
        unit = self.unit if unit is None else unit
        write = unit if self.info.dbc is None or unit != self.info.dbc.unit else None
        hinted = any(w in self.info.name.lower() for w in NAME_HINTS.get(role, ()))
        return Candidate(self.info.key, self.info.owner, self.info.name, self.info.dbc is None,
                         round(float(np.clip(score + 0.05 * hinted, 0.0, 1.0)), 3), evidence, write, sign, value_si)


def _sig(info: SignalInfo) -> _Sig:
    unit = info.dbc.unit if info.dbc is not None else UNIT_WORDS.get(info.name.rsplit("_", 1)[-1].lower())
    unit = unit if unit and unit in UNITS else None
    return _Sig(info, unit, _kind(info), info.trace.t_s)


def _kind(info: SignalInfo) -> str:
    """analog, counter (a sequence number), levels (a few integers) or constant (or a multiplexer, or empty)."""
    tr, st, dbc = info.trace, info.stats, info.dbc
    if st.n_samples < 10 or (dbc is not None and dbc.is_multiplexer) or st.value_max == st.value_min:
        return "constant"
    ends = np.r_[tr.lo, tr.hi]
    integer = (dbc is None or dbc.scale == 1 or dbc.n_choices > 0) and np.array_equal(ends, np.round(ends))
    span = st.value_max - st.value_min
    if integer and tr.per_bucket == 1:
        d = np.diff(tr.mean)
        if np.mean((d == 1) | (d < -0.5 * span)) > 0.8:
            return "counter"
        levels, changes = np.unique(tr.mean).size, int(np.sum(d != 0))
        return "levels" if levels <= 16 and (changes < 0.05 * d.size or changes <= 3 * levels) else "analog"
    return "counter" if integer and np.median(tr.hi - tr.lo) > 0.5 * span else "analog"


def _detrend(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:  # x less its moving mean (cut at the ends)
    n = min(max(1, int(round(window_s / max(float(np.median(np.diff(t))), 1e-9)))) if t.size > 1 else 1, x.size)
    return x - np.convolve(x, np.ones(n), "same") / np.convolve(np.ones(x.size), np.ones(n), "same")


def _oscillation(s: _Sig, a: float, b: float, unit: str | None) -> tuple[float, float | None]:
    """(RMS about the 0.1 s mean, the strongest frequency in MODE_BAND_HZ) of a signal on [a, b]."""
    m = (s.t >= a) & (s.t <= b)
    if s.info.trace.per_bucket / max(s.info.stats.rate_hz, 1e-9) > 0.5 / MODE_BAND_HZ[1] and m.any():  # the spread
        return float(np.mean(s.info.trace.hi[m] - s.info.trace.lo[m]) * UNITS[unit][1] / (2 * math.sqrt(2))), None
    if m.sum() < 16:
        return 0.0, None
    t, dt = s.t[m], max(float(np.median(np.diff(s.t[m]))), 1e-6)
    grid = np.arange(t[0], t[-1], dt)
    y = _detrend(grid, np.interp(grid, t, s.x(unit)[m]), 0.1)
    spec, f = np.abs(np.fft.rfft(y * np.hanning(y.size))), np.fft.rfftfreq(y.size, dt)
    band = (f >= MODE_BAND_HZ[0]) & (f <= MODE_BAND_HZ[1])
    return float(np.sqrt(np.mean(y ** 2))), (float(f[band][np.argmax(spec[band])]) if band.any() else None)


def _r_score(r: float, bound: bool = False) -> float:
    """1 inside R_RANGE_M (a ``bound``, an upper one: at or above its low end), falling off outside it."""
    lo, hi = R_RANGE_M
    if not (r > 0 and math.isfinite(r)) or (bound and r >= lo):
        return float(bound and r >= lo)
    return float(math.exp(-3 * max(math.log(lo / r), math.log(r / hi), 0.0)) * (1 - 0.02 * abs(math.log(r / 0.3))))


@dataclass(frozen=True)
class _Speed:
    """A drum (``level`` m/s, ``t_event_s`` its fall from 90 %, ``t_stop_s``) or a wheel (rad/s, its drop)."""
    sig: _Sig
    unit: str | None
    sign: float
    level: float
    t_event_s: float
    t_stop_s: float
    score: float
    evidence: str
    radius_m: float | None = None  # a wheel's, None: saturated while rolling

    def x(self) -> np.ndarray:
        return self.sign * self.sig.x(self.unit)

    def at(self, t) -> np.ndarray:
        return np.interp(t, self.sig.t, self.x())

    def t_leave(self, level: float) -> float:  # when it last was at ``level`` before it dropped
        at = np.flatnonzero((self.x() >= level) & (self.sig.t < self.t_event_s))
        return float(self.sig.t[at[-1]]) if at.size else float(self.sig.t[0])


def _drum_of(s: _Sig, unit: str | None) -> _Speed | None:
    t, x = s.t, s.x(unit)
    sign = -1.0 if abs(np.percentile(x, 1)) > abs(np.percentile(x, 99)) else 1.0
    x = sign * x
    peak = float(np.percentile(x, 99))
    rolling = x >= 0.9 * peak
    low = np.flatnonzero((x <= 0.05 * peak) & (np.cumsum(rolling) > 0))  # or the log ends while it slows:
    if peak <= 0 or (low.size == 0 and x[-1] > 0.8 * peak):
        return None
    i_stop = int(low[0]) if low.size else x.size - 1
    i_fall = int(np.flatnonzero(rolling[:i_stop])[-1]) if rolling[:i_stop].any() else 0
    fall_s, seg = float(t[i_stop] - t[i_fall]), slice(i_fall, i_stop + 1)
    rough = float(np.sqrt(np.mean(_detrend(t, x, 0.2)[seg] ** 2)) / peak)
    to_zero_s = fall_s / max(1 - x[i_stop] / peak, 0.2)  # at that rate, the time it takes to stop
    score = np.clip((to_zero_s - 0.3) / 1.0, 0, 1) * np.clip(1 - rough / 0.02, 0, 1) * (1.0 if s.unit else 0.6)
    evidence = (f"a smooth fall from {peak:.3g} to {x[i_stop]:.2g} m/s over {fall_s:.2f} s (t {t[i_fall]:.2f}-"
                f"{t[i_stop]:.2f} s{', the log ends' * (not low.size)}, roughness {100 * rough:.2f} %)"
                + (", mounted reversed" if sign < 0 else ""))
    return _Speed(s, unit, sign, peak, float(t[i_fall]), float(t[i_stop]), float(score), evidence)


def _wheel_of(s: _Sig, drum: _Speed) -> _Speed | None:
    t, raw = s.t, s.x()
    rolling = (drum.at(t) >= 0.9 * drum.level) & (t <= drum.t_event_s)
    if rolling.sum() < 5:
        return None
    sign = -1.0 if np.median(raw[rolling]) < 0 else 1.0
    v = sign * raw[rolling]
    level_raw = float(np.median(v[v >= 0.5 * np.percentile(v, 95)]))
    if level_raw <= 0:
        return None
    d = s.info.dbc
    saturated = d is not None and abs(level_raw - (d.maximum if sign > 0 else -d.minimum)) <= abs(d.scale)
    unit = s.unit or max(("rad/s", "rpm", "deg/s"),
                         key=lambda u: _r_score(drum.level / (level_raw * UNITS[u][1]), saturated))
    level, x = level_raw * UNITS[unit][1], sign * s.x(unit)
    last = np.flatnonzero(rolling & (x >= 0.5 * level))
    down = np.flatnonzero((x < 0.2 * level) & (t < drum.t_stop_s) & (t > (t[last[-1]] if last.size else -1.0)))
    if down.size == 0:
        return None
    t_drop = float(t[down[0]])
    still = (t > t_drop + 0.05) & (t < min(t_drop + 1.0, drum.t_stop_s))
    if still.sum() < 3 or abs(np.mean(x[still])) > 0.2 * level:
        return None  # it does not stay down: not a locked wheel
    turning, radius = float(drum.at(t_drop)), None if saturated else drum.level / level
    score = (0.8 if radius is None else _r_score(radius)) * (1.0 if turning >= 0.3 * drum.level else 0.2) \
        * (1.0 if s.unit else 0.8)
    evidence = (f"saturated at {level:.1f} rad/s rolling (R <= {drum.level / level:.2f} m)" if radius is None
                else f"rolls at {level:.1f} rad/s = drum / {radius:.3f} m") + f" (unit {unit}: from R)" * (not s.unit)
    evidence += f", drops to ~0 at t {t_drop:.3f} s, the drum still at {turning:.2f} m/s" + ", reversed" * (sign < 0)
    return _Speed(s, unit, sign, level, t_drop, drum.t_stop_s, float(score), evidence, radius)


def _wheels(sigs: list[_Sig], drum: _Speed) -> list[_Speed]:  # the wheel-like ones, the best first
    return sorted((w for s in sigs if s is not drum.sig and (w := _wheel_of(s, drum))), key=lambda w: -w.score)


def _ring_vote(a: _Speed, b: _Speed) -> tuple[float, str]:
    """(+1 .. -1: a is the ring .. b is; why): the oscillation after the lock, who leaves the
    rolling speed last, the faster sampling."""
    w0 = max(a.t_event_s, b.t_event_s) + 0.1
    (osc_a, freq), (osc_b, _) = (_oscillation(w.sig, w0, min(w0 + 1.5, w.t_stop_s), w.unit) for w in (a, b))
    osc_a, osc_b = max(osc_a, 1e-9), max(osc_b, 1e-9)
    lead = a.t_leave(0.97 * min(a.level, b.level)) - b.t_leave(0.97 * min(a.level, b.level))
    rate_a, rate_b = a.sig.info.stats.rate_hz, b.sig.info.stats.rate_hz
    step_s = max(w.sig.info.trace.per_bucket / max(w.sig.info.stats.rate_hz, 1e-9) for w in (a, b))  # trace steps
    # (weight, vote in [-1, 1]): twice the other's oscillation or rate, 1.5 samples later, is a full vote
    clues = [(1.0, math.log2(osc_a / osc_b)), (1.0, lead / step_s / 1.5),
             (0.5, math.log2(max(rate_a, 1e-9) / max(rate_b, 1e-9)))]
    clues = [(w, float(np.clip(c, -1, 1))) for w, c in clues]
    vote = sum(w * c for w, c in clues) / sum(w for w, _ in clues)
    s, (ring, hub) = (1, (a, b)) if vote >= 0 else (-1, (b, a))
    agree = sum(1 for _, c in clues if c * s > 0.1)
    why = (f"the ring, not the hub, of {ring.sig.info.key} and {hub.sig.info.key}: it oscillates "
           f"{(osc_a / osc_b) ** s:.2f}x the other after the lock{f' ({freq:.0f} Hz)' if freq else ''}, "
           f"leaves the rolling speed {1e3 * s * lead:+.0f} ms after it, is sampled at "
           f"{ring.sig.info.stats.rate_hz:.0f} vs {hub.sig.info.stats.rate_hz:.0f} Hz: {agree} of 3 clues agree")
    return vote, why


class _Ctx:
    """The log's signals, the roles chosen so far (a signal serves one); the drum and wheels, found once."""

    def __init__(self, inv: Inventory):
        self.sigs = [_sig(i) for i in inv.signals() if i.trace is not None]
        self.chosen: dict[str, Candidate | None] = {}  # role -> its signal, as far as decided
        self.drums, self.wheels, self.hub, self.ring, self.split, self.why = [], [], None, None, 0.5, ""
        self.events = self.radius_m = self.window = None  # (lock, drum stop) s; R m; the test (drum fall +- s)

    def pool(self, quantity: str, kinds: tuple[str, ...] = ("analog",)) -> list[_Sig]:
        taken = {c.key for c in self.chosen.values() if c is not None}
        return [s for s in self.sigs if s.kind in kinds and s.info.key not in taken
                and (s.unit is None or UNITS[s.unit][0] == quantity)]

    def find_drums(self) -> None:
        wheels, found = self.pool("angular_speed"), []
        for s in self.pool("speed"):
            # no unit: the one that puts a wheel at a tire's radius (m/s when none tells)
            tried = [d for u in ((s.unit,) if s.unit else ("m/s", "km/h", "mph")) if (d := _drum_of(s, u))]
            fit = [sum(x.score for x in w) / 2 * (min(x.level for x in w) / max(x.level for x in w) if w else 0)
                   for w in (_wheels(wheels, d)[:2] for d in tried)]  # the two best wheels, how alike their speeds
            if tried:  # other units fitting as well as the best: the unit is a guess (the role ambiguous)
                d, tie = tried[int(np.argmax(fit))], sum(f >= max(fit) - 1e-9 for f in fit) > 1
                found.append(dataclasses.replace(d, score=d.score * (0.6 if tie else 1.0)))
        top = max((d.level for d in found), default=1.0)  # the largest of the smooth ones
        self.drums = sorted((dataclasses.replace(d, score=d.score * (0.85 + 0.15 * d.level / top)) for d in found),
                            key=lambda d: -d.score)

    def find_wheels(self) -> None:
        chosen = self.chosen.get("dyno_speed_mps")
        drum = next((d for d in self.drums if chosen and d.sig.info.key == chosen.key), None)
        if drum is None:
            return
        self.window = (max(drum.t_event_s - 2.0, 0.0), drum.t_stop_s + 1.0)
        self.wheels = _wheels(self.pool("angular_speed"), drum)
        if len(self.wheels) == 1:
            self.hub, self.why = self.wheels[0], "one wheel-like signal only: hub or ring?"
        elif self.wheels:
            vote, self.why = _ring_vote(self.wheels[0], self.wheels[1])
            self.ring, self.hub = self.wheels[:2] if vote >= 0 else self.wheels[1::-1]
            self.split = 0.5 + 0.5 * abs(vote)
        self.events = None if self.hub is None else (self.hub.t_event_s, self.hub.t_stop_s)  # (lock, drum stop) s
        self.radius_m = next((w.radius_m for w in (self.hub, self.ring) if w is not None and w.radius_m), None)


def _dyno(ctx: _Ctx) -> list[Candidate]:
    ctx.find_drums()
    return [d.sig.candidate("dyno_speed_mps", d.score, d.evidence + ("" if d.sig.unit else f" (unit {d.unit}: from "
                            "the wheel's R)"), unit=d.unit, sign=d.sign, value_si=d.level) for d in ctx.drums]


def _speed(ring: bool, role: str):
    def recognise(ctx: _Ctx) -> list[Candidate]:
        if not ring:
            ctx.find_wheels()
        mine, other = (ctx.ring, ctx.hub) if ring else (ctx.hub, ctx.ring)
        return [w.sig.candidate(role, w.score * (ctx.split if w is mine else 1 - ctx.split if w is other else 0.3),
                                f"{w.evidence}; {ctx.why}" if w is mine and ring else w.evidence, unit=w.unit,
                                sign=w.sign, value_si=w.level) for w in ctx.wheels]
    return recognise


def _load(ctx: _Ctx) -> list[Candidate]:
    out = []
    for s in ctx.pool("force"):
        if (m := float(np.median(s.x()))) == 0:
            continue
        cv, unit = float(np.std(s.x()) / abs(m)), s.unit or ("kN" if abs(m) < 100 else "N")
        n = abs(m) * UNITS[unit][1]
        score = np.clip(1 - cv / 0.1, 0, 1) * (1.0 if 200 <= n <= 1e5 else 0.3) * (1.0 if s.unit else 0.7)
        out.append(s.candidate("normal_load_n", score, f"near-constant, {n:.0f} N (sd {100 * cv:.1f} %)"
                               + ("" if s.unit else f" (unit {unit}: from its size)"), unit=unit,
                               sign=1.0 if m > 0 else -1.0, value_si=n))
    return out


def _step(s: _Sig, t_lock: float, t_stop: float) -> tuple[float, float, float, float, float] | None:
    """(score, base, plateau, step time, lead before the lock) of ~0-then-a-step (as logged)."""
    t, x = s.t, s.x()
    x = -x if abs(x.min()) > abs(x.max()) else x
    held, before = (t >= t_lock) & (t <= t_stop), t < t_lock - 0.3
    if held.sum() < 3 or before.sum() < 3:
        return None
    base, peak = float(np.median(x[before])), float(np.median(x[held]))
    below = np.flatnonzero((x < base + 0.5 * (peak - base)) & (t < t_lock + 0.05))
    if peak <= 0 or below.size == 0 or below[-1] + 1 >= t.size:
        return None
    lead = t_lock - (t_step := float(t[below[-1] + 1]))
    timing = 1.0 if -0.02 <= lead <= 0.5 else float(np.clip((2 - lead) / 1.5, 0, 1)) if lead > 0 else 0.0
    return float(np.clip(1 - abs(base) / peak / 0.1, 0, 1) * np.mean(x[held] >= 0.5 * peak) * timing), base, peak, \
        t_step, lead


def _brake(quantity: str, role: str):
    def recognise(ctx: _Ctx) -> list[Candidate]:
        load, out = ctx.chosen.get("normal_load_n"), []
        torque_nm = (load.value_si if load else 2000.0) * (ctx.radius_m or 0.3)  # F_z R: about what locks the wheel
        for s in ctx.pool(quantity) if ctx.events else ():
            if (step := _step(s, *ctx.events)) is None:
                continue
            (score, base, peak, t_step, lead), unit = step, s.unit
            if unit is None:  # torque or pressure: by its size against F_z R
                unit = next((u for u in ("Nm", "kNm") if 0.5 <= peak * UNITS[u][1] / torque_nm <= 8), None)
                if (unit is None) == (quantity == "torque"):
                    continue
                unit, score = unit or next(u for below, u in PRESSURE_SIZES if peak < below), score * 0.6
            out.append(s.candidate(role, score, f"~0 ({base:.3g}) until t {t_step:.3f} s, then a step to {peak:.4g} "
                                   f"{unit}, {1e3 * lead:.0f} ms before the wheel drops"
                                   + ("" if s.unit else " (unit: from its size)"), unit=unit,
                                   value_si=peak * UNITS[unit][1]))
        return out
    return recognise


def _twist(ctx: _Ctx) -> list[Candidate]:
    out = []
    for s in ctx.pool("angle"):
        m = (s.t >= ctx.events[0] + 0.05) & (s.t <= min(ctx.events[0] + 1.5, ctx.events[1])) if ctx.ring else s.t < 0
        if m.sum() < 20:
            continue
        turned = np.cumsum((ctx.ring.at(t := s.t[m]) - ctx.hub.at(t)) * np.gradient(t))  # ring - hub, integrated
        a, b = _detrend(t, s.x()[m], 0.1), _detrend(t, turned, 0.1)
        if np.std(a) == 0 or np.std(b) == 0:
            continue
        r, slope = float(np.corrcoef(a, b)[0, 1]), float(np.polyfit(b, a, 1)[0])  # logged units per rad
        unit = s.unit or min(("rad", "deg", "mrad"), key=lambda u: abs(math.log(max(abs(slope), 1e-12) * UNITS[u][1])))
        out.append(s.candidate("ring_twist_rad", max(r, 0.0) * (1.0 if s.unit else 0.8), f"follows the integral of "
                               f"ring - hub after the lock (r = {r:.2f}, {slope * UNITS[unit][1]:.2f} rad per rad)",
                               unit=unit))
    return out


def _phase(ctx: _Ctx) -> list[Candidate]:
    out = []
    for s in ctx.pool("count", ("levels",)):
        changes = s.t[1:][np.diff(s.x()) != 0]
        near = any(abs(c - e) < 1.5 for c in changes for e in ctx.events or ())
        named = bool(s.info.dbc and s.info.dbc.n_choices)
        out.append(s.candidate("test_phase", 0.5 + 0.3 * near + 0.2 * named, f"{np.unique(s.x()).size} integer "
                               f"levels, {changes.size} changes" + (", at the test's events" if near else "")
                               + (", named in the DBC" if named else ""), unit=""))
    return out


# role -> its recogniser, in the order they run (the drum first: the others read the test's timeline from it)
RECOGNISERS = {"dyno_speed_mps": _dyno, "wheel_speed_radps": _speed(False, "wheel_speed_radps"),
               "ring_speed_radps": _speed(True, "ring_speed_radps"), "normal_load_n": _load,
               "brake_torque_nm": _brake("torque", "brake_torque_nm"),
               "brake_pressure_pa": _brake("pressure", "brake_pressure_pa"), "ring_twist_rad": _twist,
               "test_phase": _phase}


def propose(inv: Inventory) -> Proposal:
    """Every role of ``ROLES``: the signal that behaves like it, how sure, and why (module doc)."""
    ctx, roles = _Ctx(inv), []
    for role, recognise in RECOGNISERS.items():
        taken = {c.key for c in ctx.chosen.values() if c is not None}
        cands = sorted((c for c in recognise(ctx) if c.key not in taken), key=lambda c: -c.score)
        chosen = ctx.chosen[role] = cands[0] if cands and cands[0].score >= MIN_SCORE else None
        second = cands[1].score if len(cands) > 1 else 0.0  # the confidence: less where a second one scores near
        confidence = round(chosen.score - 0.5 * second, 3) if chosen else 0.0
        ambiguous = chosen is not None and confidence < AMBIGUOUS_BELOW
        roles.append(RoleProposal(role, chosen, confidence, ambiguous, tuple(cands[:3])))
    return Proposal(tuple(roles), ctx.events[0] if ctx.events else None, ctx.radius_m, ctx.window)
