"""What a fit cannot see for itself, said with it (``rigreplay fit``'s text and JSON):

- ``assumptions``: what the fit took from the files instead of the data. The drum alone sees
  mu F_z / M: the rig file's drum mass is taken, not fitted, and a drum mass off by x % moves mu
  by x % (then the model_friction check of ``analyze`` cannot tell them apart either); the
  stiffness law's shape, the inertias, the bristles are the tire file's.
- ``v_star_shifts``: per event, the model's v* with the starting and with the fitted tire beside
  v* measured from the same event's data (analysis/, the linear growth rate: no tire parameter's
  value in it). A fit that moves the model's v* away from the measured one says so: the law the
  tire file assumes does not describe the tire, and the fitted values absorb what it misses.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .analysis.result import Status


@dataclass(frozen=True)
class VStarShift:
    """One fitted event's v* (m/s): measured (with its interval), and the model's with the starting and
    the fitted tire."""
    log: str
    event: int
    measured_mps: float | None
    measured_ci_mps: tuple[float, float] | None
    model_before_mps: float | None
    model_after_mps: float | None
    moved_away_from_measured: bool  # the fit moved the model's v* away from the measured one (beyond the measured interval)

    def describe(self) -> str:
        """The shift in one line, with a warning when the fit moved the model away from the measurement."""
        def num(x):
            return "none" if x is None else f"{x:.2f} m/s"

        text = (f"{self.log} event {self.event}: model v* {num(self.model_before_mps)} -> {num(self.model_after_mps)} "
                f"with the fitted tire; measured {num(self.measured_mps)}")
        if self.moved_away_from_measured:
            text += (": the fit moved the model AWAY from the measurement (the tire file's friction law, or the rig "
                     "file's drum mass, does not describe this test: the drum sees only mu F_z / M; the fitted values "
                     "absorb what the model misses: do not read them as the tire's)")
        return text


def assumptions(res, rig) -> list[str]:
    """What the fit ``res`` took from the tire and ``rig`` files instead of the data, one line each
    (with the bristle sensitivity when K_T or C_T was fitted)."""
    fitted = {x for x, p in res.parameters.items() if p.state == "fitted"}
    out = []
    if fitted & {"mu_s", "mu_c", "vs", "alpha"}:
        out.append(f"drum_mass_kg {rig.drum_mass_kg:g} taken from the rig file ({rig.source}), not fitted: the drum's "
                   "deceleration gives mu F_z / M, so a drum mass off by x % moves the fitted mu by x %")
    out.append("the sidewall's stiffness law (its shape), J_r, the bristle constants and the suspension taken from the "
               "tire and rig files")
    if {"kt", "ct"} & fitted:
        out.extend(bristle_sensitivity(res, rig))
    return out


BRISTLE_FACTOR = 2.0  # the contact stiffness tried against the tire file's: a lab's sigma0 is rarely measured


def bristle_sensitivity(res, rig) -> list[str]:
    """How far K_T at lock and C_T move when the torsion fit is repeated (the first event with a
    torsion fit, the fitted friction, the parameters fitted) with the bristle stiffness sigma0 x BRISTLE_FACTOR: the contact's stiffness and the
    sidewall's add in the one frequency the log shows, so the data cannot tell them apart; a
    friction law with another contact stiffness (a relaxation length) lands in K_T this way."""
    import dataclasses

    from .fit import _fit_torsion

    if not res.torsion:
        return []
    ev, b = res.torsion[0]  # the fit's own torsion fit of its first event that had one (the fitted friction)
    free = tuple(x for x in ("ct", "kt") if res.parameters[x].state == "fitted")
    if any(res.parameters[x].state == "not_identifiable" for x in ("ct", "kt")):
        # that fit freed a parameter the result then held (not identifiable): the base fits what the other does
        base, _ = _fit_torsion([ev], res.tire, rig, free, [], kt_starts=(1.0,))
        if not base:
            return []
        b = base[0][1]
    alt = dataclasses.replace(res.tire, sigma0_per_m=res.tire.sigma0_per_m * BRISTLE_FACTOR)
    # from the fitted tire, whose stiffness is the answer but for sigma0's share: one start is enough
    other, _ = _fit_torsion([ev], alt, rig, free, [], kt_starts=(1.0,))
    if not other:
        return []
    o = other[0][1]
    words = []
    if "kt" in free:
        words.append(f"K_T at lock {b.kt_at_lock_nm_per_rad:.0f} -> {o.kt_at_lock_nm_per_rad:.0f} N m/rad "
                     f"({100 * (o.kt_at_lock_nm_per_rad / b.kt_at_lock_nm_per_rad - 1):+.1f} %)")
    if "ct" in free:
        words.append(f"C_T {b.ct_nms_per_rad:.3g} -> {o.ct_nms_per_rad:.3g} N m s/rad "
                     f"({100 * (o.ct_nms_per_rad / b.ct_nms_per_rad - 1):+.0f} %)")
    return [f"sigma0_per_m {res.tire.sigma0_per_m:g} taken from the tire file, not fitted: with sigma0 x{BRISTLE_FACTOR:g} "
            f"the torsion fit of {Path(ev.log).name} event {ev.index} gives {', '.join(words)} (the contact's stiffness and the sidewall's add up in the one "
            "frequency the log shows: the data cannot tell them apart)"]


def v_star_shifts(res, tire_before, rig) -> list[VStarShift]:
    """Each fitted event analyzed with the starting tire and with the fitted one (the same data)."""
    from .analysis.analyze import analyze

    out = []
    seen = {}
    for ev in res.events:
        key = id(ev.recording)
        if key not in seen:
            seen[key] = (analyze(ev.recording, tire_before, rig), analyze(ev.recording, res.tire, rig))
        before, after = seen[key]
        b = next((e for e in before.summary().events if e.event == ev.index), None)
        a = next((e for e in after.summary().events if e.event == ev.index), None)
        if a is None or b is None:
            continue
        m, ci = a.v_star_measured_mps, a.v_star_measured_ci_mps
        away = False
        if a.v_star_measured_status == Status.MEASURED and m is not None and ci is not None \
                and a.v_star_model_mps is not None and b.v_star_model_mps is not None:
            outside = not ci[0] <= a.v_star_model_mps <= ci[1]
            away = outside and abs(a.v_star_model_mps - m) > abs(b.v_star_model_mps - m) + 0.05
        out.append(VStarShift(ev.log, ev.index, m, ci, b.v_star_model_mps, a.v_star_model_mps, away))
    return out
