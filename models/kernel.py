"""The equations of docs/model.md, written once as numba-compiled kernels.

Simulation (``rosenbrock``), equilibria and eigen-analysis (``equilibrium``, ``bifurcation``)
all call these functions; nothing else restates the physics.

State vector (always 6 long): ``y = [theta_r, omega_r, z, theta_w, omega_w, v]``
(ring angle [rad], ring speed [rad/s], bristle deflection [m], hub angle [rad],
hub speed [rad/s], drum speed [m/s]). The 3-state model (rigid suspension) keeps
``theta_w = omega_w = 0`` (their rates are 0); with the drum frozen, ``v`` is constant.

Parameters travel as one float64 vector ``p`` (indices below) plus a tuple of tables
``tab = (kt_x, kt_k, kt_T, drive_t, drive_v, drive_fz)``; empty arrays mean "not used".
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .jit_cache import announce_compiling

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


# --- layout of the parameter vector ----------------------------------------------------------
R, JR, JW, CT, KT, KST, CST, S0, S1, S2, MUS, MUC, VS, ALPHA, KAPPA, FZ, M, SUSP, DRUM = range(19)
# brake on a free-rolling hub (SUSP_FREE only): ramp start [s], rate [Nm/s], maximum [Nm],
# and the hub speed [rad/s] over which the brake's Coulomb torque is regularised (tanh)
TB_T0, TB_RATE, TB_MAX, W_EPS, TB_SHAPE = range(19, 24)
NP = 24
# brake-torque shapes (p[TB_SHAPE]), each rising from TB_T0 to TB_MAX with initial slope TB_RATE
# (a step has none: TB_MAX at once)
TB_RAMP, TB_STEP, TB_EXPONENTIAL = 0.0, 1.0, 2.0
# state indices
TH_R, W_R, Z, TH_W, W_W, V = range(6)
NY = 6
# hub modes (p[SUSP]): held rigidly, held by the compliant suspension (locked wheel), or
# rolling freely with the brake torque acting on it (the rig simulator's pre-lock phase;
# then theta_w, omega_w are the hub's own angle and speed)
SUSP_RIGID, SUSP_COMPLIANT, SUSP_FREE = 0.0, 1.0, 2.0


@njit(cache=True)
def n_states(p):
    """5 states (theta_r, omega_r, z, theta_w, omega_w) on a compliant suspension, else 3."""
    return 5 if p[SUSP] == SUSP_COMPLIANT else 3
# drum modes (p[DRUM]): frozen speed, road-load drum equation, driven by the drive table
DRUM_FROZEN, DRUM_COUPLED, DRUM_DRIVEN = 0.0, 1.0, 2.0


# --- LuGre friction -----------------------------------------------------------------------------
@njit(cache=True)
def stribeck(v_r, mu_s, mu_c, vs, alpha):
    """g(v_r) = mu_c + (mu_s - mu_c) exp(-|v_r/v_s|^alpha)."""
    return mu_c + (mu_s - mu_c) * np.exp(-np.abs(v_r / vs) ** alpha)


@njit(cache=True)
def abs_vr_times_dg(v_r, mu_s, mu_c, vs, alpha):
    """|v_r| * g'(v_r), finite everywhere (g' alone is infinite at v_r = 0 when alpha < 1)."""
    x = np.abs(v_r / vs) ** alpha
    return -(mu_s - mu_c) * alpha * x * np.exp(-x) * np.sign(v_r)


@njit(cache=True)
def dg_dv(v, mu_s, mu_c, vs, alpha):
    """g'(v) for v != 0 (used at equilibria, where v > 0)."""
    return abs_vr_times_dg(v, mu_s, mu_c, vs, alpha) / np.abs(v)


# --- sidewall ----------------------------------------------------------------------------------
@njit(cache=True)
def sidewall(d, kt_lin, kx, kk, kT):
    """Sidewall torque T_T(d) [Nm] and tangent stiffness dT/dd [Nm/rad] at deflection d [rad].

    No table: linear, K_T * d. Table (docs/model.md assumption): piecewise-linear tangent
    stiffness, torque its integral, constant tangent past the last point, odd symmetry.
    """
    n = kx.size
    if n == 0:
        return kt_lin * d, kt_lin
    a = np.abs(d)
    s = 1.0 if d >= 0.0 else -1.0
    if a >= kx[n - 1]:
        return s * (kT[n - 1] + kk[n - 1] * (a - kx[n - 1])), kk[n - 1]
    i = np.searchsorted(kx, a, side="right") - 1
    dx = a - kx[i]
    slope = (kk[i + 1] - kk[i]) / (kx[i + 1] - kx[i])
    return s * (kT[i] + kk[i] * dx + 0.5 * slope * dx * dx), kk[i] + slope * dx


@njit(cache=True)
def sidewall_inverse(torque, kt_lin, kx, kk, kT):
    """Deflection d [rad] with T_T(d) = torque (the torque is strictly increasing in d)."""
    n = kx.size
    if n == 0:
        return torque / kt_lin
    a = np.abs(torque)
    s = 1.0 if torque >= 0.0 else -1.0
    if a >= kT[n - 1]:
        return s * (kx[n - 1] + (a - kT[n - 1]) / kk[n - 1])
    i = np.searchsorted(kT, a, side="right") - 1
    slope = (kk[i + 1] - kk[i]) / (kx[i + 1] - kx[i])
    c = a - kT[i]
    # 0.5*slope*dx^2 + kk[i]*dx - c = 0, in the form that does not cancel
    return s * (kx[i] + 2.0 * c / (kk[i] + np.sqrt(kk[i] * kk[i] + 2.0 * slope * c)))


def cumulative_torque(kx: np.ndarray, kk: np.ndarray) -> np.ndarray:
    """Torque at the table's points: trapezoidal integral of the piecewise-linear tangent."""
    if kx.size == 0:
        return kx.copy()
    return np.concatenate([[0.0], np.cumsum(0.5 * (kk[1:] + kk[:-1]) * np.diff(kx))])


# --- forcing: drum speed and load ------------------------------------------------------------
@njit(cache=True)
def _interp_at(j, x, xp, fp):
    """np.interp(x, xp, fp) for a scalar x, given j = searchsorted(xp, x, "right") - 1: the same
    arithmetic and edge cases as numpy's (and numba's) ``interp`` (its result bit for bit), without
    the arrays a scalar call of it allocates, and one search for every table on the same times."""
    n = xp.size
    if np.isnan(x):
        return x
    if j < 0:
        return fp[0]
    if j >= n - 1 or xp[j] == x:
        return fp[min(j, n - 1)]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    r = slope * (x - xp[j]) + fp[j]
    if np.isnan(r):  # as numpy: a NaN one way, the other way; a flat stretch its value
        r = slope * (x - xp[j + 1]) + fp[j + 1]
        if np.isnan(r) and fp[j] == fp[j + 1]:
            r = fp[j]
    return r


@njit(cache=True)
def forcing(t, y, p, tab):
    """Drum speed v [m/s], its rate if driven [m/s^2], and normal load F_z [N] at time t."""
    drive_t, drive_v, drive_fz = tab[3], tab[4], tab[5]
    fz = p[FZ]
    n = drive_t.size
    if n == 0:  # no drive (``pack`` refuses a driven drum without one of >= 2 samples)
        return y[V], 0.0, fz
    j = np.searchsorted(drive_t, t, side="right") - 1  # one search for the load, the speed and its rate
    fz = _interp_at(j, t, drive_t, drive_fz)
    if p[DRUM] == DRUM_DRIVEN:
        v = _interp_at(j, t, drive_t, drive_v)
        i = min(max(j, 0), n - 2)
        vdot = (drive_v[i + 1] - drive_v[i]) / (drive_t[i + 1] - drive_t[i])
        return v, vdot, fz
    return y[V], 0.0, fz


@njit(cache=True)
def brake_torque(t, p):
    """Brake torque [Nm]: 0 before TB_T0, then by p[TB_SHAPE] — a ramp of TB_RATE per second up
    to TB_MAX; a step to TB_MAX; or TB_MAX (1 - exp(-(t - TB_T0) TB_RATE / TB_MAX)), a first-order
    pressure build-up with the same initial slope."""
    dt = t - p[TB_T0]
    if dt < 0.0:
        return 0.0
    if p[TB_SHAPE] == TB_STEP:
        return p[TB_MAX]
    if p[TB_SHAPE] == TB_EXPONENTIAL:
        return p[TB_MAX] * (1.0 - np.exp(-dt * p[TB_RATE] / p[TB_MAX]))
    return min(dt * p[TB_RATE], p[TB_MAX])


# --- right-hand side ---------------------------------------------------------------------------
@njit(cache=True)
def rhs(t, y, p, tab, out):
    """dy/dt of docs/model.md's ring / hub / bristle / drum equations, written into ``out``."""
    v, vdot, fz = forcing(t, y, p, tab)
    r = p[R]
    w_r, z = y[W_R], y[Z]
    compliant = p[SUSP] == SUSP_COMPLIANT
    free = p[SUSP] == SUSP_FREE
    th_w = y[TH_W] if compliant or free else 0.0
    w_w = y[W_W] if compliant or free else 0.0
    v_r = v - r * w_r  # slip velocity, > 0 while the drum surface outruns the ring
    g = stribeck(v_r, p[MUS], p[MUC], p[VS], p[ALPHA])
    zdot = v_r - p[S0] * np.abs(v_r) * z / g - p[KAPPA] * r * np.abs(w_r) * z
    mu = p[S0] * z + p[S1] * zdot + p[S2] * v_r
    tt, _ = sidewall(y[TH_R] - th_w, p[KT], tab[0], tab[1], tab[2])
    tc = p[CT] * (w_r - w_w)
    out[TH_R] = w_r
    out[W_R] = (fz * r * mu - tt - tc) / p[JR]
    out[Z] = zdot
    if compliant:
        out[TH_W] = w_w
        out[W_W] = (tt + tc - p[KST] * th_w - p[CST] * w_w) / p[JW]
    elif free:
        out[TH_W] = w_w
        out[W_W] = (tt + tc - brake_torque(t, p) * np.tanh(w_w / p[W_EPS])) / p[JW]
    else:
        out[TH_W] = 0.0
        out[W_W] = 0.0
    if p[DRUM] == DRUM_COUPLED:
        out[V] = -mu * fz / p[M]
    elif p[DRUM] == DRUM_DRIVEN:
        out[V] = vdot
    else:
        out[V] = 0.0
    return mu


@njit(cache=True)
def jacobian(t, y, p, tab, out):
    """Analytic d(rhs)/dy into ``out`` (6 x 6).

    The |omega_r| term has derivative sign(omega_r), taken as 0 at omega_r = 0: at the
    equilibrium this is docs/model.md's first-harmonic argument (|omega_r| has no component at
    the oscillation frequency), and it is what np.sign gives.
    """
    out[:, :] = 0.0
    v, _, fz = forcing(t, y, p, tab)
    r = p[R]
    w_r, z = y[W_R], y[Z]
    compliant = p[SUSP] == SUSP_COMPLIANT
    free = p[SUSP] == SUSP_FREE
    th_w = y[TH_W] if compliant or free else 0.0
    v_r = v - r * w_r
    g = stribeck(v_r, p[MUS], p[MUC], p[VS], p[ALPHA])
    h = abs_vr_times_dg(v_r, p[MUS], p[MUC], p[VS], p[ALPHA])
    s0, s1, s2, kap = p[S0], p[S1], p[S2], p[KAPPA]
    # bristle rate zdot(v_r, omega_r, z)
    dzd_vr = 1.0 - s0 * z * np.sign(v_r) / g + s0 * z * h / (g * g)
    dzd_z = -s0 * np.abs(v_r) / g - kap * r * np.abs(w_r)
    dzd_w = -r * dzd_vr - kap * r * np.sign(w_r) * z
    v_is_state = p[DRUM] != DRUM_DRIVEN  # driven: v comes from the drive table, not from y
    dzd_v = dzd_vr if v_is_state else 0.0
    # mu = s0 z + s1 zdot + s2 v_r
    dmu_z = s0 + s1 * dzd_z
    dmu_w = s1 * dzd_w - s2 * r
    dmu_v = s1 * dzd_v + (s2 if v_is_state else 0.0)
    _, k = sidewall(y[TH_R] - th_w, p[KT], tab[0], tab[1], tab[2])
    jr, ct = p[JR], p[CT]
    out[TH_R, W_R] = 1.0
    out[W_R, TH_R] = -k / jr
    out[W_R, W_R] = (fz * r * dmu_w - ct) / jr
    out[W_R, Z] = fz * r * dmu_z / jr
    out[W_R, V] = fz * r * dmu_v / jr
    out[Z, W_R] = dzd_w
    out[Z, Z] = dzd_z
    out[Z, V] = dzd_v
    if compliant:
        jw = p[JW]
        out[W_R, TH_W] = k / jr
        out[W_R, W_W] = ct / jr
        out[TH_W, W_W] = 1.0
        out[W_W, TH_R] = k / jw
        out[W_W, W_R] = ct / jw
        out[W_W, TH_W] = -(k + p[KST]) / jw
        out[W_W, W_W] = -(ct + p[CST]) / jw
    elif free:
        jw = p[JW]
        sech = 1.0 / np.cosh(y[W_W] / p[W_EPS])
        out[W_R, TH_W] = k / jr
        out[W_R, W_W] = ct / jr
        out[TH_W, W_W] = 1.0
        out[W_W, TH_R] = k / jw
        out[W_W, W_R] = ct / jw
        out[W_W, TH_W] = -k / jw
        out[W_W, W_W] = -(ct + brake_torque(t, p) * sech * sech / p[W_EPS]) / jw
    if p[DRUM] == DRUM_COUPLED:
        m = p[M]
        out[V, W_R] = -fz * dmu_w / m
        out[V, Z] = -fz * dmu_z / m
        out[V, V] = -fz * dmu_v / m


# --- equilibrium at a frozen drum speed --------------------------------------------------------
@njit(cache=True)
def equilibrium(v, p, tab, out):
    """docs/model.md's equilibrium at drum speed v > 0 and load p[FZ], written into ``out`` (6,)."""
    g = stribeck(v, p[MUS], p[MUC], p[VS], p[ALPHA])
    torque = p[FZ] * p[R] * (g + p[S2] * v)
    th_w = torque / p[KST] if p[SUSP] == SUSP_COMPLIANT else 0.0
    out[TH_R] = th_w + sidewall_inverse(torque, p[KT], tab[0], tab[1], tab[2])
    out[W_R] = 0.0
    out[Z] = g / p[S0]
    out[TH_W] = th_w
    out[W_W] = 0.0
    out[V] = v
