"""Start values for a new tire or rig file read from one of its logs (``rigreplay new ... --from
LOG``): what a log can say without a model, each value with how it was found, put into the
commented template (templates.py) in place of the paper's value.

- ``radius_m``: the drum speed over the wheel speed while the tire rolls freely (before the first
  brake apply or lock, drum above 1 m/s; the median, and the spread of the ratio). Assumes the
  free-rolling slip is negligible (a few tenths of a percent for a tire rolling without torque).
- ``normal_load_n``: the median measured F_z over the braking events' locked phase.
- ``drum_mass_kg``: a hint only. While the wheel is locked the drum is decelerated by the tire's
  friction alone, M dv/dt = -mu F_z (assumption: no drum motor torque and no bearing drag during
  the test), so a braking test measures M / mu = F_z / |dv/dt|; the value written assumes
  ``MU_ASSUMED`` (the paper's M of 400 kg rests on the same assumption, docs/model.md), and the
  comment gives M / mu so a lab with a weighed drum can use that instead.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

MU_ASSUMED = 0.8  # the locked tire's friction coefficient assumed for the drum-mass hint


@dataclass(frozen=True)
class Hint:
    """One start value for a template's key, and how it was found (for the file's comment)."""
    key: str  # the template's key
    value: float
    how: str  # how it was found, for the file's comment


def radius_hint(rec, events) -> Hint | None:
    """``radius_m``: the median drum / wheel speed ratio (m) while rolling freely before the first
    event's brake; None without the speeds or 20 such samples."""
    f = rec.frame
    if not events or "wheel_speed_radps" not in f.columns or "dyno_speed_mps" not in f.columns:
        return None
    ev = events[0]
    t_end = (ev.t_brake_s if ev.t_brake_s is not None else ev.t_lock_s - 0.3) - 0.05
    t, v, w = f["t_s"].to_numpy(), f["dyno_speed_mps"].to_numpy(), f["wheel_speed_radps"].to_numpy()
    m = (t < t_end) & np.isfinite(v) & np.isfinite(w) & (v > 1.0) & (np.abs(w) > 1.0)
    if m.sum() < 20:
        return None
    r = v[m] / np.abs(w[m])
    q1, med, q3 = np.percentile(r, [25, 50, 75])
    return Hint("radius_m", float(med), f"drum / wheel speed rolling freely, median of {int(m.sum())} samples "
                                        f"(quartiles {q1:.4f}-{q3:.4f} m)")


def _locked(rec, events, role: str):
    f = rec.frame
    if role not in f.columns:
        return None
    parts = [(f["t_s"].to_numpy()[e.i_rest:e.i_end], f[role].to_numpy()[e.i_rest:e.i_end]) for e in events]
    return [(t[np.isfinite(y)], y[np.isfinite(y)]) for t, y in parts if np.isfinite(y).sum() >= 20]


def load_hint(rec, events) -> Hint | None:
    """``normal_load_n``: the median measured F_z (N) over the events' locked phases; None without it."""
    parts = _locked(rec, events, "normal_load_n")
    if not parts:
        return None
    fz = np.concatenate([y for _, y in parts])
    return Hint("normal_load_n", float(np.median(fz)), f"median measured F_z over {len(parts)} locked phase(s)")


def drum_mass_hint(rec, events, normal_load_n: float | None) -> Hint | None:
    """``drum_mass_kg``: F_z / the locked drum's deceleration, times ``MU_ASSUMED`` (a hint only);
    None without a load or a measurable deceleration."""
    parts = _locked(rec, events, "dyno_speed_mps")
    if not parts or normal_load_n is None:
        return None
    decel = [-np.polyfit(t, v, 1)[0] for t, v in parts if t[-1] - t[0] > 0.3]
    decel = [a for a in decel if a > 0.05]
    if not decel:
        return None
    a = float(np.median(decel))
    per_mu = normal_load_n / a
    return Hint("drum_mass_kg", MU_ASSUMED * per_mu,
                f"a HINT: the locked drum decelerates at {a:.3f} m/s^2 under F_z {normal_load_n:.0f} N, so "
                f"M / mu = {per_mu:.0f} kg; written for mu = {MU_ASSUMED} (replace with your drum's inertia / radius^2)")


def hints(rec, kind: str) -> list[Hint]:
    """The start values a log gives for a ``kind`` ("tire" or "rig") file."""
    from .analysis.events import EventOptions, find_events

    events = find_events(rec, EventOptions())
    if kind == "tire":
        return [h for h in (radius_hint(rec, events),) if h is not None]
    load = load_hint(rec, events)
    return [h for h in (load, drum_mass_hint(rec, events, load.value if load else None)) if h is not None]


def fill(template: str, found: list[Hint], source: str) -> str:
    """``template`` with each hint's key set to its value, the comment saying where it came from."""
    out = template
    for h in found:
        pattern = re.compile(rf"^{h.key}\s*=.*?$(\n {{10,}}#.*$)*", re.M)
        line = f"{h.key} = {h.value:.4g}".ljust(30) + f"# from {source}: {h.how}"
        out, n = pattern.subn(line.replace("\\", "\\\\"), out, count=1)
        if n != 1:
            out += f"\n{line}\n"
    return out
