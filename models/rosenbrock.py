"""A compiled Rosenbrock 4(3) integrator (L-stable enough for the stiff bristle) for the kernel.

Why hand-written: scipy's stiff solvers (Radau, BDF, LSODA) call a Python right-hand side
at every stage, which is what the speed target is measured against; numba cannot call
them. The method is Shampine's Rosenbrock 4(3) parameter set (Shampine 1982, as tabulated
in Numerical Recipes' ``stiff``) with the kernel's analytic Jacobian, an embedded
third-order error estimate, scipy-style RMS error norm and step control, and cubic Hermite
dense output. It calls the kernel's ``rhs`` and ``jacobian`` directly (numba can cache that; it
cannot cache a solver that takes functions as arguments); tests check it on the kernel's
own linear limit (an unloaded ring: a damped oscillator beside the stiff bristle).

Status codes (like scipy's ``OdeResult.status``): 0 reached t_end, 1 the drum came to rest
(terminal event, state at that instant returned), -1 step size underflow, -2 too many
steps, -3 non-finite state.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .jit_cache import announce_compiling
from .kernel import jacobian as jac
from .kernel import rhs

announce_compiling()  # one line on stderr when kernels start compiling (a cold cache)


GAM = 0.5
A21, A31, A32 = 2.0, 48.0 / 25.0, 6.0 / 25.0
C21, C31, C32 = -8.0, 372.0 / 25.0, 12.0 / 5.0
C41, C42, C43 = -112.0 / 125.0, -54.0 / 125.0, -2.0 / 5.0
B1, B2, B3, B4 = 19.0 / 9.0, 0.5, 25.0 / 108.0, 125.0 / 108.0
E1, E2, E3, E4 = 17.0 / 54.0, 7.0 / 36.0, 0.0, 125.0 / 108.0
C1X, C2X, C3X, C4X = 0.5, -1.5, 121.0 / 50.0, 29.0 / 250.0
A2X, A3X = 1.0, 0.6

STATUS_MESSAGES = {
    0: "reached the end of the interval",
    1: "the drum came to rest",  # (or whichever terminal level the caller set)
    -1: "step size fell below the floor (the problem may be discontinuous here)",
    -2: "too many steps",
    -3: "the state became non-finite",
}


@njit(cache=True)
def _lu(a, piv):
    n = a.shape[0]
    for c in range(n):
        m = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[m, c]):
                m = r
        piv[c] = m
        if a[m, c] == 0.0:
            return False
        if m != c:
            for j in range(n):
                a[c, j], a[m, j] = a[m, j], a[c, j]
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            a[r, c] = f
            for j in range(c + 1, n):
                a[r, j] -= f * a[c, j]
    return True


@njit(cache=True)
def _solve(a, piv, b):
    n = a.shape[0]
    for c in range(n):
        m = piv[c]
        if m != c:
            b[c], b[m] = b[m], b[c]
    for r in range(n):
        s = b[r]
        for j in range(r):
            s -= a[r, j] * b[j]
        b[r] = s
    for r in range(n - 1, -1, -1):
        s = b[r]
        for j in range(r + 1, n):
            s -= a[r, j] * b[j]
        b[r] = s / a[r, r]


@njit(cache=True)
def _hermite(t, t0, h, y0, f0, y1, f1, out):
    s = (t - t0) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


@njit(cache=True)
def integrate(t0, t_end, y0, p, tab, t_eval, rtol, atol, h0, max_steps, rest_index, rest_level, nonautonomous, out, y_last):
    """Integrate the kernel's dy/dt = rhs(t, y, p, tab) from t0 to t_end.

    ``out[i]`` receives y(t_eval[i]) (rows past a terminal event stay as they were).
    ``y_last`` receives the state where the integration ended.
    ``rest_index >= 0`` stops when y[rest_index] (e.g. the drum speed) falls to ``rest_level``
    (terminal event, status 1; the state at that instant goes to ``y_last``).
    Returns (status, t_reached, n_steps, n_rejected, n_rhs).
    """
    n = y0.size
    y = y0.copy()
    f0 = np.zeros(n)
    f1 = np.zeros(n)
    ft = np.zeros(n)
    dfdt = np.zeros(n)
    ynew = np.zeros(n)
    ystage = np.zeros(n)
    g1 = np.zeros(n)
    g2 = np.zeros(n)
    g3 = np.zeros(n)
    g4 = np.zeros(n)
    err = np.zeros(n)
    J = np.zeros((n, n))
    W = np.zeros((n, n))
    piv = np.zeros(n, np.int64)
    tmp = np.zeros(n)
    t = t0
    h = min(h0, t_end - t0)
    n_steps = 0
    n_rej = 0
    n_rhs = 1
    k_eval = 0
    while k_eval < t_eval.size and t_eval[k_eval] < t0:
        k_eval += 1
    while k_eval < t_eval.size and t_eval[k_eval] == t0:
        out[k_eval, :] = y
        k_eval += 1
    rhs(t, y, p, tab, f0)
    while t < t_end:
        if n_steps >= max_steps:
            y_last[:] = y
            return -2, t, n_steps, n_rej, n_rhs
        hmin = 1e-13 * max(abs(t), 1.0)
        if h < hmin:
            y_last[:] = y
            return -1, t, n_steps, n_rej, n_rhs
        if t + h > t_end:
            h = t_end - t
        jac(t, y, p, tab, J)
        if nonautonomous:
            dt = 1e-7 * max(abs(t), h)
            rhs(t + dt, y, p, tab, ft)
            n_rhs += 1
            for i in range(n):
                dfdt[i] = (ft[i] - f0[i]) / dt
        accepted = False
        while not accepted:
            for i in range(n):
                for j in range(n):
                    W[i, j] = -J[i, j]
                W[i, i] += 1.0 / (GAM * h)
            if not _lu(W, piv):
                h *= 0.5
                if h < hmin:
                    y_last[:] = y
                    return -1, t, n_steps, n_rej, n_rhs
                continue
            for i in range(n):
                g1[i] = f0[i] + h * C1X * dfdt[i]
            _solve(W, piv, g1)
            for i in range(n):
                ystage[i] = y[i] + A21 * g1[i]
            rhs(t + A2X * h, ystage, p, tab, tmp)
            for i in range(n):
                g2[i] = tmp[i] + h * C2X * dfdt[i] + C21 * g1[i] / h
            _solve(W, piv, g2)
            for i in range(n):
                ystage[i] = y[i] + A31 * g1[i] + A32 * g2[i]
            rhs(t + A3X * h, ystage, p, tab, tmp)
            for i in range(n):
                g3[i] = tmp[i] + h * C3X * dfdt[i] + (C31 * g1[i] + C32 * g2[i]) / h
            _solve(W, piv, g3)
            for i in range(n):
                g4[i] = tmp[i] + h * C4X * dfdt[i] + (C41 * g1[i] + C42 * g2[i] + C43 * g3[i]) / h
            _solve(W, piv, g4)
            n_rhs += 2
            e2 = 0.0
            finite = True
            for i in range(n):
                ynew[i] = y[i] + B1 * g1[i] + B2 * g2[i] + B3 * g3[i] + B4 * g4[i]
                err[i] = E1 * g1[i] + E2 * g2[i] + E3 * g3[i] + E4 * g4[i]
                sc = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
                e2 += (err[i] / sc) ** 2
                if not np.isfinite(ynew[i]):
                    finite = False
            e = np.sqrt(e2 / n)
            if not finite or not np.isfinite(e):
                h *= 0.25
                n_rej += 1
                if h < hmin:
                    y_last[:] = y
                    return -3, t, n_steps, n_rej, n_rhs
                continue
            if e <= 1.0:
                accepted = True
            else:
                n_rej += 1
                h *= max(0.2, 0.9 * e ** -0.25)
                if h < hmin:
                    y_last[:] = y
                    return -1, t, n_steps, n_rej, n_rhs
        rhs(t + h, ynew, p, tab, f1)
        n_rhs += 1
        n_steps += 1
        t_next = t + h
        status = 0
        if rest_index >= 0 and ynew[rest_index] <= rest_level < y[rest_index]:
            # locate the drum's rest inside the step on the dense output
            lo, hi = t, t_next
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                _hermite(mid, t, h, y, f0, ynew, f1, tmp)
                if tmp[rest_index] > rest_level:
                    lo = mid
                else:
                    hi = mid
            t_next = hi
            status = 1
        while k_eval < t_eval.size and t_eval[k_eval] <= t_next:
            _hermite(t_eval[k_eval], t, h, y, f0, ynew, f1, tmp)
            out[k_eval, :] = tmp
            k_eval += 1
        if status == 1:
            _hermite(t_next, t, h, y, f0, ynew, f1, tmp)
            tmp[rest_index] = rest_level
            y_last[:] = tmp
            return 1, t_next, n_steps, n_rej, n_rhs
        t = t_next
        y[:] = ynew
        f0[:] = f1
        h *= min(5.0, max(0.2, 0.9 * max(e, 1e-10) ** -0.25))
    y_last[:] = y
    return 0, t, n_steps, n_rej, n_rhs
