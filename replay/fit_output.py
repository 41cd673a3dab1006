"""What a fit writes: the tire file with the fitted values and their covariance, and the curves
the fit's .rrd draws (measured against fitted); its JSON document: fit_document.py."""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..models import Rig
from ..models.identify import drum_speed_model
from .fit import PARAMETERS, TIRE_KEYS, V_MIN_MPS, FitResult, Parameter, drum_event


def _fmt(p: Parameter) -> str:
    unit = TIRE_KEYS[p.name][1]
    if p.state == "fitted":
        return f"{p.name} = {p.value:.5g} +- {p.sd:.2g}{' ' + unit if unit else ''}"
    return f"{p.name} = {p.value:.5g} ({p.state.replace('_', ' ')})"


def fitted_tire_toml(source: Path, res: FitResult, logs: list[Path]) -> str:
    """The starting tire file with the fitted values and an ``[uncertainty]`` table (their
    covariance, in the tire file's keys; ``kt_factor`` is the factor on the stiffness law)."""
    import tomli_w

    doc = tomllib.loads(source.read_text())
    doc.pop("uncertainty", None)
    doc["name"] = f"{doc.get('name', 'tire')}-fitted"
    t = res.tire
    for x in ("mu_s", "mu_c", "vs", "alpha", "ct"):
        if res.parameters[x].state == "fitted":
            doc[TIRE_KEYS[x][0]] = round(float(getattr(t, TIRE_KEYS[x][0])), 6)
    if res.parameters["kt"].state == "fitted":
        if t.kt_table is None:
            doc["kt_nm_per_rad"] = round(float(t.kt_nm_per_rad), 3)
        else:
            doc["kt_table"]["tangent_nm_per_rad"] = [round(float(x), 3) for x in t.kt_table.tangent_nm_per_rad]
    if res.covariance_names:
        doc["uncertainty"] = {"parameters": [TIRE_KEYS[x][0] for x in res.covariance_names],
                              "covariance": [[float(v) for v in row] for row in res.covariance],
                              "note": "1-sigma covariance of the fitted values (kt_factor: the factor on the "
                                      "stiffness law), from rigreplay fit"}
    n_ev = len(res.events)
    head = [f"# Fitted by `rigreplay fit` from {len(logs)} log(s), {n_ev} braking event(s); other values from {source}."]
    head += ["# " + "; ".join(_fmt(res.parameters[x]) for x in PARAMETERS)]
    if res.kt_at_lock_nm_per_rad is not None and res.parameters["kt"].state == "fitted":
        head.append(f"# effective K_T at lock {res.kt_at_lock_nm_per_rad:.0f} +- {res.kt_at_lock_sd_nm_per_rad:.0f} "
                    f"N m/rad. Details: the companion .fit.json.")
    return "\n".join(head) + "\n" + tomli_w.dumps(doc)


@dataclass(frozen=True)
class FitCurve:
    """One measured quantity of one event beside what the fit makes of it (for the fit's view)."""
    entity: str  # e.g. /fit/event_0/drum_speed_mps
    label: str
    quantity: str  # "drum_speed_mps", "ring_speed_radps", "wheel_speed_radps" or "ring_twist_rad"
    recording: object  # the event's Recording (for its timelines)
    t_s: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray


def fit_curves(res: FitResult, rig: Rig) -> list[FitCurve]:
    """Measured vs fitted drum speed per event, and the speeds after lock with the fitted model's."""
    out = []
    p = res.tire
    for ev, _ in res.friction:
        de = drum_event(ev)
        vm = drum_speed_model(de, p.mu_s, p.mu_c, p, rig, v_min_mps=V_MIN_MPS)
        out.append(FitCurve(f"/fit/event_{res.events.index(ev)}/drum_speed_mps",
                            f"{Path(ev.log).name} #{ev.index}: drum speed [m/s]", "drum_speed_mps", ev.recording,
                            de.t_s, de.dyno_speed_mps, vm))
    units = {"ring_speed_radps": "ring speed [rad/s]", "wheel_speed_radps": "hub speed [rad/s]",
             "ring_twist_rad": "sidewall twist [rad]"}
    for ev, t in res.torsion:
        for c, meas in t.measured.items():
            out.append(FitCurve(f"/fit/event_{res.events.index(ev)}/{c}", f"{Path(ev.log).name} #{ev.index}: {units[c]}",
                                c, ev.recording, t.t_s, meas, t.fitted[c]))
    return out
