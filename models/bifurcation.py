"""De-stabilizing (Hopf) speeds: every crossing of sigma(v) = 0, and sweeps over parameters.

Two routes to the same crossings:

* ``crossings`` — the reference: numpy eigenvalues on a speed grid, each sign change of
  sigma bracketed and polished with ``scipy.optimize.brentq``.
* ``crossings_many`` — compiled and parallel over many parameter vectors at once (the
  sweeps): the stability of each Jacobian is decided by the Routh-Hurwitz test on its
  characteristic polynomial, and each change of stability is bisected. Tests hold the two
  routes to each other.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from . import kernel as k
from .errors import ArgumentError
from .jit_cache import announce_compiling
from .params import Rig, Tire
from .stability import growth_rate_packed
from .system import KERNEL_INDEX, pack, with_value

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


# Default speed range [m/s] searched for crossings, and its grid. The floor avoids v = 0,
# where the equilibrium (and so sigma) is undefined.
V_MIN_MPS = 0.1
V_MAX_MPS = 30.0
N_GRID = 300  # reference route
N_GRID_FAST = 150  # compiled route (0.2 m/s brackets, then bisection)
MAX_CROSSINGS = 8


@dataclass(frozen=True)
class Crossings:
    """All speeds where sigma(v) = 0 inside [v_min, v_max], highest first."""

    crossings_mps: tuple[float, ...]
    destabilizing: tuple[bool, ...]  # sigma > 0 just below this crossing
    v_min_mps: float
    v_max_mps: float
    frequency_at_v_star_hz: float | None = field(default=None)
    unstable_at_v_max: bool = False  # sigma > 0 at the top of the range: v* (if any) lies above it

    @property
    def v_star_mps(self) -> float | None:
        """The highest crossing below which the system is unstable (None if there is none)."""
        for v, d in zip(self.crossings_mps, self.destabilizing, strict=True):
            if d:
                return v
        return None


def speed_grid(v_min_mps: float, v_max_mps: float, n: int) -> np.ndarray:
    """``n`` speeds from ``v_min_mps`` to ``v_max_mps``, geometrically spaced."""
    if not (0 < v_min_mps < v_max_mps):
        raise ArgumentError("speed range", f"need 0 < v_min_mps < v_max_mps, got {v_min_mps}, {v_max_mps}")
    # geometric: narrow unstable bands live at low speed (a 0.3 m/s band near 0.3 m/s is missed by
    # a 0.2 m/s linear step, not by a 3.9 % one)
    return np.geomspace(v_min_mps, v_max_mps, n)


def crossings_packed(p, tab, *, v_min_mps=V_MIN_MPS, v_max_mps=V_MAX_MPS, n_grid=N_GRID, xtol_mps=1e-9) -> Crossings:
    """``crossings`` on packed parameters ``p`` and table ``tab``: every sign change of sigma on an
    ``n_grid`` speed grid (m/s) polished with ``brentq`` to ``xtol_mps``, with the frequency at v*."""
    from scipy.optimize import brentq

    v = speed_grid(v_min_mps, v_max_mps, n_grid)
    sig = growth_rate_packed(v, p, tab).sigma_per_s

    def sigma(x):
        return growth_rate_packed(x, p, tab).sigma_per_s[0]

    found = []
    for i in np.flatnonzero(np.sign(sig[:-1]) != np.sign(sig[1:])):
        root = brentq(sigma, v[i], v[i + 1], xtol=xtol_mps)
        found.append((root, bool(sig[i] > 0)))
    found.sort(reverse=True)
    crossed = (tuple(r for r, _ in found), tuple(d for _, d in found), v_min_mps, v_max_mps)
    v_star = Crossings(*crossed).v_star_mps
    freq = None if v_star is None else float(growth_rate_packed(v_star, p, tab).frequency_hz[0])
    return Crossings(*crossed, freq, bool(sig[-1] > 0))


def crossings(tire: Tire, rig: Rig, *, model: int | None = None, normal_load_n: float | None = None, **grid) -> Crossings:
    """Every sigma = 0 crossing for one tire on one rig (the reference route)."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    return crossings_packed(p, tab, **grid)


# --- compiled route ----------------------------------------------------------------------------
@njit(cache=True)
def _charpoly(a, n, c):
    """Characteristic polynomial lambda^n + c[1] lambda^(n-1) + ... + c[n] (Faddeev-LeVerrier)."""
    mk = np.zeros((n, n))
    am = np.zeros((n, n))
    c[0] = 1.0
    for kk in range(1, n + 1):
        for i in range(n):
            mk[i, i] += c[kk - 1]
        # am = a @ mk
        for i in range(n):
            for j in range(n):
                s = 0.0
                for l in range(n):
                    s += a[i, l] * mk[l, j]
                am[i, j] = s
        tr = 0.0
        for i in range(n):
            tr += am[i, i]
        c[kk] = -tr / kk
        mk[:, :] = am


@njit(cache=True)
def _routh_stable(c, n):
    """Routh-Hurwitz: all roots in the open left half-plane (a zero pivot counts as not)."""
    for i in range(n + 1):
        if c[i] <= 0.0:
            return False
    width = n // 2 + 1
    r0 = np.zeros(width + 1)
    r1 = np.zeros(width + 1)
    for j in range(width):
        if 2 * j <= n:
            r0[j] = c[2 * j]
        if 2 * j + 1 <= n:
            r1[j] = c[2 * j + 1]
    for _ in range(n - 1):
        if r1[0] <= 0.0:
            return False
        r2 = np.zeros(width + 1)
        for j in range(width):
            r2[j] = (r1[0] * r0[j + 1] - r0[0] * r1[j + 1]) / r1[0]
        r0 = r1
        r1 = r2
    return r1[0] > 0.0


@njit(cache=True)
def _stable_at(v, p, tab, n, y, jac, a, c):
    k.equilibrium(v, p, tab, y)
    k.jacobian(0.0, y, p, tab, jac)
    # scale time so the coefficients stay O(1); stability does not change
    s = 0.0
    for i in range(n):
        for j in range(n):
            s = max(s, abs(jac[i, j]))
    for i in range(n):
        for j in range(n):
            a[i, j] = jac[i, j] / s
    _charpoly(a, n, c)
    return _routh_stable(c, n)


@njit(parallel=True, cache=True)
def _crossings_many(P, tab, v_grid, n_bisect, out, below_unstable):
    m = P.shape[0]
    for row in prange(m):
        p = P[row].copy()
        p[k.DRUM] = k.DRUM_FROZEN
        n = k.n_states(p)
        y = np.zeros(k.NY)
        jac = np.zeros((k.NY, k.NY))
        a = np.zeros((n, n))
        c = np.zeros(n + 1)
        found = 0
        prev = _stable_at(v_grid[0], p, tab, n, y, jac, a, c)
        for i in range(1, v_grid.size):
            cur = _stable_at(v_grid[i], p, tab, n, y, jac, a, c)
            if cur != prev:
                lo, hi = v_grid[i - 1], v_grid[i]
                for _ in range(n_bisect):
                    mid = 0.5 * (lo + hi)
                    if _stable_at(mid, p, tab, n, y, jac, a, c) == prev:
                        lo = mid
                    else:
                        hi = mid
                # store highest first later; here in ascending speed
                if found < out.shape[1]:
                    out[row, found] = 0.5 * (lo + hi)
                    below_unstable[row, found] = not prev
                found += 1
            prev = cur


def crossings_many(P: np.ndarray, tab, *, v_min_mps=V_MIN_MPS, v_max_mps=V_MAX_MPS, n_grid=N_GRID_FAST, n_bisect=32):
    """Crossings for many parameter vectors (rows of P) sharing one set of tables.

    Returns ``(crossings_mps, destabilizing)``, each (rows, MAX_CROSSINGS), highest first,
    NaN / False where there are fewer crossings.
    """
    P = np.ascontiguousarray(np.atleast_2d(P), float)
    v = speed_grid(v_min_mps, v_max_mps, n_grid)
    out = np.full((P.shape[0], MAX_CROSSINGS), np.nan)
    below = np.zeros((P.shape[0], MAX_CROSSINGS), bool)
    _crossings_many(P, tab, v, n_bisect, out, below)
    order = np.argsort(-np.nan_to_num(out, nan=-np.inf), axis=1)
    return np.take_along_axis(out, order, 1), np.take_along_axis(below, order, 1)


def v_star_of(crossings_mps: np.ndarray, destabilizing: np.ndarray) -> np.ndarray:
    """Highest destabilizing crossing per row (NaN where none)."""
    masked = np.where(destabilizing, crossings_mps, np.nan)
    with np.errstate(all="ignore"):
        return np.where(np.isnan(masked).all(axis=1), np.nan, np.nanmax(np.nan_to_num(masked, nan=-np.inf), axis=1))


@dataclass(frozen=True)
class Sweep:
    """v* over a grid of parameter values; ``v_star_mps`` has one axis per swept name."""

    names: tuple[str, ...]
    values: tuple[np.ndarray, ...]
    v_star_mps: np.ndarray
    crossings_mps: np.ndarray  # v_star_mps.shape + (MAX_CROSSINGS,)


def sweep(tire: Tire, rig: Rig, axes: dict[str, np.ndarray], *, model: int | None = None,
          normal_load_n: float | None = None, **grid) -> Sweep:
    """v* over the Cartesian product of the given parameter axes (any number of them)."""
    names = tuple(axes)
    values = tuple(np.asarray(axes[n], float) for n in names)
    for n, vals in zip(names, values, strict=True):
        for x in vals.ravel():
            with_value(tire, rig, n, float(x))  # each value by the rules of a parameter file
    mesh = np.meshgrid(*values, indexing="ij")
    p0, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    P = np.repeat(p0[None, :], mesh[0].size if mesh else 1, axis=0)
    for name, vals in zip(names, mesh, strict=True):
        idx, new_tab = _index_of(tire, rig, name, model, normal_load_n)
        if new_tab is not None:
            tab = new_tab
        P[:, idx] = vals.ravel()
    cr, d = crossings_many(P, tab, **grid)
    shape = tuple(v.size for v in values)
    return Sweep(names, values, v_star_of(cr, d).reshape(shape), cr.reshape(shape + (MAX_CROSSINGS,)))


def _index_of(tire, rig, name, model, normal_load_n):
    """Kernel index of a named parameter; sweeping K_T replaces a sidewall table by a constant."""
    if name not in KERNEL_INDEX:
        with_value(tire, rig, name, 1.0)  # raises the error that lists the known names
    new_tab = None
    if name == "kt_nm_per_rad" and tire.kt_table is not None:
        t2, r2 = with_value(tire, rig, name, 1.0)
        _, new_tab = pack(t2, r2, model=model, normal_load_n=normal_load_n)
    return KERNEL_INDEX[name], new_tab
