"""The design inverse: which value of one tire or rig parameter puts v* at a target speed.

v*(x) is scanned on a geometric grid with the compiled sweep (``bifurcation.sweep``), and every
bracket where v*(x) - target changes sign (v* defined at both ends) is refined with Brent's
method on the reference route (``bifurcation.crossings``). All solutions are returned, in
increasing x: v* need not be monotonic in a parameter (the paper's Figure 5).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bifurcation import crossings, sweep
from .errors import ArgumentError
from .params import Rig, Tire
from .system import KERNEL_PARAMETERS, with_value


@dataclass(frozen=True)
class Design:
    """What ``solve`` found: every value of parameter ``name`` in ``range_`` that puts v* at the target
    (m/s), and the span of v* met in the range."""
    name: str
    target_v_star_mps: float
    values: tuple[float, ...]  # every value in the range that puts v* at the target
    range_: tuple[float, float]
    v_star_span_mps: tuple[float, float] | None  # lowest and highest v* met in the range (None: no v* at all)


def current_value(tire: Tire, rig: Rig, name: str) -> float:
    """The value parameter ``name`` has in ``tire`` or ``rig`` (a tire with a table: its stiffness at zero
    twist, N m/rad); ``ParameterError`` if the model does not read it."""
    owner = {kp.name: kp.owner for kp in KERNEL_PARAMETERS}.get(name)
    if owner is None:
        with_value(tire, rig, name, 1.0)  # the error that lists what can be varied
    value = getattr(tire if owner == "tire" else rig, name)
    if value is None:  # K_T of a tire with a table: its stiffness at zero twist
        value = tire.tangent_stiffness_nm_per_rad(0.0)
    return float(value)


def solve(tire: Tire, rig: Rig, name: str, target_v_star_mps: float, *, lo: float | None = None,
          hi: float | None = None, model: int | None = None, normal_load_n: float | None = None,
          n_grid: int = 120) -> Design:
    """The values of tire/rig parameter ``name`` that put the model's v* at ``target_v_star_mps``,
    searched in ``lo``..``hi`` (default x0/10..10 x0): a ``Design`` with every value found (none
    when no value in the range reaches the target) and the span of v* over the range; raises
    ``ArgumentError`` for a target that is not a positive speed or an empty range."""
    from scipy.optimize import brentq

    if not (np.isfinite(target_v_star_mps) and target_v_star_mps > 0):
        raise ArgumentError("--target-v-star-mps", f"must be a positive speed, got {target_v_star_mps}")
    x0 = current_value(tire, rig, name)
    lo = x0 / 10 if lo is None else lo
    hi = x0 * 10 if hi is None else hi
    with_value(tire, rig, name, lo), with_value(tire, rig, name, hi)  # both ends valid values of the parameter
    if not lo < hi:
        raise ArgumentError("--range", f"needs LO < HI, got {lo:g}:{hi:g}")
    grid = np.geomspace(lo, hi, n_grid) if lo > 0 else np.linspace(lo, hi, n_grid)
    v = sweep(tire, rig, {name: grid}, model=model, normal_load_n=normal_load_n).v_star_mps
    finite = np.isfinite(v)
    span = (float(np.min(v[finite])), float(np.max(v[finite]))) if finite.any() else None

    def gap(x: float) -> float:
        t, r = with_value(tire, rig, name, x)
        vs = crossings(t, r, model=model, normal_load_n=normal_load_n).v_star_mps
        return np.nan if vs is None else vs - target_v_star_mps

    found = []
    d = v - target_v_star_mps
    for i in np.flatnonzero(finite[:-1] & finite[1:] & (np.sign(d[:-1]) != np.sign(d[1:]))):
        a, b = grid[i], grid[i + 1]
        ga, gb = gap(a), gap(b)
        if np.isfinite(ga) and np.isfinite(gb) and ga * gb <= 0:
            found.append(float(brentq(gap, a, b, xtol=1e-9 * max(1.0, abs(b)))))
    return Design(name, float(target_v_star_mps), tuple(found), (float(lo), float(hi)), span)
