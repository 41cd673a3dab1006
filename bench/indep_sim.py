"""An independent generator of locked-wheel braking rig logs, for the estimator benchmarks.

A second simulator of the seed paper's physics, written from ``docs/model.md`` and
``../shared/MODEL.md`` only, the way a test uses an independent reference: it imports NOTHING
from the project (``rigreplay``, ``models/``, ``decoders/``, ``replay/``): numpy, scipy's
``solve_ivp``, cantools and python-can only. It writes a folder in the layout of the foreign
corpus (``../shared/foreign_logs/``) so that ``bench/foreign.py``'s ``cases(folder)`` reads it:
per case ``NAME.blf``, ``NAME.tire.toml``, ``NAME.rig.toml``, ``NAME.truth.json``; shared
``daq_rig.dbc`` (the file name ``foreign.cases`` expects; its layout is this rig's own, below)
and ``channels.toml``.

    .venv/bin/python bench/indep_sim.py --out DIR [--only NAME ...]

skips the cases whose four files exist and are newer than this script; ``generate(out_dir)``
does the same for a bench.

Equations (MODEL.md; states θ_r, ω_r, z, θ_w, ω_w, v)
---------------------------------------------------------
- slip ``v_r = v − R ω_r``; Stribeck ``g(v_r) = μ_c + (μ_s − μ_c) exp(−|v_r/v_s|^α)``
- bristle ``ż = v_r − σ0 |v_r| z / g(v_r) − κ R |ω_r| z`` with ``κ = 7/(6 L)`` (uniform load)
- friction ``μ = σ0 z + σ1 ż + σ2 v_r``
- ring ``J_r ω̇_r = F_z R μ − K_T (θ_r − θ_w) − C_T (ω_r − ω_w)`` (constant K_T)
- hub, compliant suspension ``J_w ω̇_w = K_T (θ_r − θ_w) + C_T (ω_r − ω_w) − K_ST θ_w − C_ST ω_w``;
  rigid suspension: θ_w ≡ ω_w ≡ 0 (3 states)
- drum in road-load mode ``M v̇ = −μ F_z``, ``F_z(t) = F_z0 + A sin(2π f t)`` (a small ripple,
  10 N at 0.8 Hz by default, which the ring equation sees too).
The integrator carries the sidewall twist ``δ = θ_r − θ_w`` in place of θ_r (a linear change of
coordinates: it is continuous across the release below). ``solve_ivp(LSODA, rtol=1e-8)`` with a
small ``max_step`` (2e-4 s): the |v_r| and |ω_r| terms are left non-smooth, not smoothed.

The test, phase by phase (this generator's own lock model)
----------------------------------------------------------
1. Free rolling, ``0 ≤ t < t_brake``: ring = hub = v0/R, z = 0, v = v0 (no slip, no friction).
2. Braked approach: the brake prescribes the HUB's speed kinematically (the brake never slips),
   either ``exp``: ``ω_hub = (v0/R) exp(−(t − t_brake)/τ)`` (τ 10–200 ms) until it reaches
   ``LOCK_RADPS`` = 0.05 rad/s, or ``const``: a constant deceleration to an abrupt stop at 0
   ``tau_s`` after the apply. The ring follows through the sidewall (ring, bristle and drum equations with
   ω_w = ω_hub(t)); the suspension is not yet engaged.
3. Release ("lock"), when the hub reaches that speed: the hub is handed to the suspension with
   θ_w = 0 (the suspension untwisted) and ω_w = the hub's speed at that instant (0.05 rad/s or 0;
   rigid rig: θ_w ≡ ω_w ≡ 0); δ, ω_r, z, v carry over. The locked 5- (or 3-) state model with
   the drum runs until the drum is below ``STOP_MPS`` = 0.01 m/s (``stop_time_s``).
4. Tail (``tail_s``): the drum held at 0, ring and hub still integrated, the brake still on.
The brake-torque channel is the brake's applied (clamp) torque, the response of an actuator to a
step command at t_brake: first order (12 ms), or in some cases second order with overshoot
(ζ = 0.4, 14 Hz). It does not act on the physics (the hub's motion is prescribed).

Sensors (seeded RNG: the same case and seed give the same log, byte for byte)
------------------------------------------------------------------------------
- ring speed (rad/s, 1 kHz, some cases 500 Hz / 2 kHz): white noise, optionally a first-order
  low-pass (40–80 Hz) and a latency of a few ms, saturating at the DBC's ±40.96 rad/s;
- hub speed (rpm, 500 Hz): white noise, or a toothed wheel (N teeth a revolution, direction
  sensing): the teeth passed over the sample interval × (2π/N) / interval, 0 when less than one
  tooth passed; saturating at ±327.67 rpm (34.3 rad/s, i.e. above 9.26 m/s);
- drum speed (m/s, 200 Hz), load (N, 100 Hz: the ripple + noise), brake torque (Nm, 100 Hz);
- every channel's timestamps jittered (Gaussian, 25 µs), ~0.2 % of frames dropped at random;
  timestamps absolute from ``EPOCH``.
CAN layout (``DBC`` below): its own ids 0x2A0–0x2A4, Intel byte order, signed 16-bit signals.

Truth (``NAME.truth.json``)
---------------------------
``v_star_mps``, ``crossings_mps``: the frozen-speed Hopf speeds of the locked model (3- or
5-state as the rig) at the nominal load: this module's own Jacobian at the equilibrium
(ω_r = ω_w = 0, z* = g(v)/σ0, θ_w* = T*/K_ST, δ* = T*/K_T, T* = F_z R (g(v) + σ2 v)) by central
differences of its own right-hand side, the κR|ω_r|z term linearised with derivative 0
(``jacobian`` evaluates it frozen at its equilibrium value, |ω_r*| = 0); σ(v) = max Re λ on a
0.01 m/s grid over 0.05–30 m/s, sign changes refined with brentq; v* = the highest crossing with
σ > 0 just below (None if none). ``lock_time_s`` = the release (phase 3), ``stop_time_s``, in
seconds from the log's first frame. ``params`` as the foreign corpus names them (KST, CST, Jw are
null on a rigid rig); besides: ``v_lock_mps`` (the drum at the release), ``brake_time_s``,
``lock_model``, ``sensors``, ``seed``, ``peak_ring_after_lock_radps``.

Tests: ``tests/bench_support/test_indep_sim.py`` (σ(v) against MODEL.md's quasi-static criterion
and the foreign corpus's truth, the growth rate against a frozen-speed simulation, a log decoded
back with cantools).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

EPOCH = 1_712_000_000.0  # the log's absolute time origin [s]
LOCK_RADPS = 0.05  # the exponential approach hands the hub to the suspension at this speed
STOP_MPS = 0.01  # the drum has stopped
MAX_STEP_S = 2e-4
GRID_HZ = 20000.0  # the fine grid the sensors sample from
DBC_NAME = "daq_rig.dbc"  # bench/foreign.py's cases() looks for this name

DBC = """VERSION "indep-rig-1"

NS_ :

BS_:

BU_: TRIG BENCH

BO_ 672 TR_RING: 8 TRIG
 SG_ RingSeq : 0|8@1+ (1,0) [0|255] "" BENCH
 SG_ RingOmega : 16|16@1- (0.00125,0) [-40.96|40.95875] "rad/s" BENCH

BO_ 673 TR_HUB: 8 TRIG
 SG_ HubSpeed : 0|16@1- (0.01,0) [-327.68|327.67] "rpm" BENCH

BO_ 674 TR_DRUM: 8 TRIG
 SG_ DrumSpeed : 8|16@1- (0.001,0) [-32.768|32.767] "m/s" BENCH

BO_ 675 TR_LOAD: 8 TRIG
 SG_ WheelLoad : 0|16@1- (0.2,0) [-6553.6|6553.4] "N" BENCH

BO_ 676 TR_BRAKE: 8 TRIG
 SG_ BrakeTorque : 0|16@1- (0.2,0) [-6553.6|6553.4] "Nm" BENCH

CM_ BO_ 672 "Ring (belt) speed, rad/s, 1 kHz unless the case says otherwise";
CM_ BO_ 673 "Hub speed, rpm, 500 Hz (some cases a toothed wheel)";
CM_ BO_ 674 "Drum surface speed, m/s, 200 Hz";
CM_ BO_ 675 "Normal load, N, 100 Hz";
CM_ BO_ 676 "Brake (clamp) torque, Nm, 100 Hz";
"""

CHANNELS = """# indep_sim.py's rig: its own ids, Intel byte order, signed 16-bit, rad/s / rpm / m/s / N / Nm
[roles.dyno_speed_mps]
sources = [ { signal = "TR_DRUM.DrumSpeed" } ]
[roles.wheel_speed_radps]
sources = [ { signal = "TR_HUB.HubSpeed" } ]
[roles.ring_speed_radps]
sources = [ { signal = "TR_RING.RingOmega" } ]
[roles.normal_load_n]
sources = [ { signal = "TR_LOAD.WheelLoad" } ]
[roles.brake_torque_nm]
sources = [ { signal = "TR_BRAKE.BrakeTorque" } ]
"""

# channel -> (message, signal, the unit's factor from SI, the DBC's range)
SIGNALS = {
    "ring": ("TR_RING", "RingOmega", 1.0, (-40.96, 40.95875), 0.00125),
    "hub": ("TR_HUB", "HubSpeed", 60.0 / (2 * math.pi), (-327.68, 327.67), 0.01),
    "drum": ("TR_DRUM", "DrumSpeed", 1.0, (-32.768, 32.767), 0.001),
    "load": ("TR_LOAD", "WheelLoad", 1.0, (-6553.6, 6553.4), 0.2),
    "brake": ("TR_BRAKE", "BrakeTorque", 1.0, (-6553.6, 6553.4), 0.2),
}


# ---------------------------------------------------------------------------------------------
# physics

@dataclass(frozen=True)
class Params:
    KT: float = 10000.0  # sidewall stiffness [N·m/rad]
    CT: float = 1.5  # sidewall damping [N·m·s/rad]
    Jr: float = 0.4
    R: float = 0.27
    L: float = 0.2
    s0: float = 623.0
    s1: float = 1.72
    s2: float = 0.0
    mus: float = 1.0
    muc: float = 0.6
    vs: float = 10.0
    alpha: float = 0.75
    KST: float = 9400.0
    CST: float = 9.0
    Jw: float = 0.2
    Fz: float = 2100.0  # nominal load [N]
    M: float = 400.0  # drum's equivalent mass [kg]
    suspension: str = "compliant"  # or "rigid"
    # the tire-road friction law (FRICTION_LAWS below); "lugre" is MODEL.md's, the others are not
    law: str = "lugre"
    relax_m: float = 0.004  # "relax": the relaxation length of the static map [m]
    rs_mu0: float = 0.75  # "rate_state": mu at the reference speed in steady sliding
    rs_v0: float = 5.0  # its reference speed [m/s]
    rs_a: float = 0.02  # direct effect
    rs_b: float = 0.12  # evolution effect (b > a: velocity weakening)
    rs_dc: float = 0.002  # characteristic slip distance [m]
    fade: float = 0.0  # "lugre" with heat fade: mu_s, mu_c x (1 - fade (1 - exp(-t_braked / fade_tau_s)))
    fade_tau_s: float = 3.0
    shape: str = "exp"  # the Stribeck curve: "exp" (MODEL.md's), "gauss_rational" (1 / (1 + (v/v_s)^2))

    @property
    def kappa(self) -> float:
        return 7.0 / (6.0 * self.L)

    @property
    def rigid(self) -> bool:
        return self.suspension == "rigid"


def stribeck(vr: float, p: Params, fade: float = 1.0) -> float:
    """The steady-state friction curve g(v_r): MODEL.md's exponential Stribeck curve, or (``shape``
    "gauss_rational") a rational one, mu_c + (mu_s - mu_c) / (1 + (v_r/v_s)^2); x ``fade``."""
    x = abs(vr / p.vs)
    weak = math.exp(-x ** p.alpha) if p.shape == "exp" else 1.0 / (1.0 + x * x)
    return fade * (p.muc + (p.mus - p.muc) * weak)


# The friction laws: each has one internal state z (its meaning the law's own) and gives
# (z', mu) from the slip velocity v_r, z and |omega_r|; ``z_eq`` is z in steady sliding at v_r = v > 0,
# ``mu_eq`` the friction there. Written from the literature, not from the project's code:
# - lugre: MODEL.md (Canudas de Wit et al., average lumped LuGre with the kappa R |omega_r| z term);
# - relax: a static friction map reached through a first-order lag in slip distance (the
#   relaxation-length model of tire dynamics, e.g. Pacejka's "Tire and Vehicle Dynamics" ch. 7):
#   mu' = (|v_r| + 0.01) / L_rel (g(v_r) sgn(v_r) - mu), z = mu;
# - elastoplastic: Dupont et al. (2002): z' = v_r (1 - a(z, v_r) sigma0 z sgn(v_r) / g(v_r)), with
#   a = 0 below the breakaway deflection 0.7 z_ss, 1 beyond z_ss = g / sigma0, a half sine between
#   (no presliding drift, no |omega_r| term), mu = sigma0 z + sigma1 z' + sigma2 v_r;
# - rate_state: Dieterich-Ruina, ageing law: mu = mu0 + a ln(|v_r|/V0) + b ln(V0 theta / D_c),
#   theta' = 1 - |v_r| theta / D_c, z = theta; steady mu = mu0 + (a - b) ln(v/V0).
V_EPS = 1e-4  # |v_r| floor of the rate-and-state logarithms [m/s]


def _lugre(vr, z, abs_wr, p, fade):
    g = stribeck(vr, p, fade)
    zd = vr - p.s0 * abs(vr) * z / g - p.kappa * p.R * abs_wr * z
    return zd, p.s0 * z + p.s1 * zd + p.s2 * vr


def _relax(vr, z, abs_wr, p, fade):
    target = math.copysign(stribeck(vr, p, fade), vr)
    return (abs(vr) + 0.01) / p.relax_m * (target - z), z + p.s2 * vr


def _elastoplastic(vr, z, abs_wr, p, fade):
    g = stribeck(vr, p, fade)
    z_ss = g / p.s0
    z_ba = 0.7 * z_ss
    az = abs(z)
    if math.copysign(1.0, z) != math.copysign(1.0, vr) or az <= z_ba:
        a = 0.0  # presliding, or moving back towards z = 0: elastic only
    elif az >= z_ss:
        a = 1.0
    else:
        a = 0.5 * math.sin(math.pi * (az - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)) + 0.5
    zd = vr * (1.0 - a * p.s0 * z * math.copysign(1.0, vr) / g)
    return zd, p.s0 * z + p.s1 * zd + p.s2 * vr


def _rate_state(vr, z, abs_wr, p, fade):
    speed = abs(vr) + V_EPS
    theta = max(z, 1e-12)
    mu = fade * (p.rs_mu0 + p.rs_a * math.log(speed / p.rs_v0) + p.rs_b * math.log(p.rs_v0 * theta / p.rs_dc))
    return 1.0 - speed * theta / p.rs_dc, mu * math.tanh(vr / 1e-3) + p.s2 * vr  # (sgn regularised over 1 mm/s)


FRICTION_LAWS = {"lugre": _lugre, "relax": _relax, "elastoplastic": _elastoplastic, "rate_state": _rate_state}


def z_eq(v: float, p: Params, fade: float = 1.0) -> float:
    if p.law == "relax":
        return stribeck(v, p, fade)
    if p.law == "rate_state":
        return p.rs_dc / (abs(v) + V_EPS)
    return stribeck(v, p, fade) / p.s0


def mu_eq(v: float, p: Params, fade: float = 1.0) -> float:
    if p.law == "rate_state":
        return fade * (p.rs_mu0 + (p.rs_a - p.rs_b) * math.log((abs(v) + V_EPS) / p.rs_v0)) + p.s2 * v
    return stribeck(v, p, fade) + p.s2 * v


def fade_at(t: float, p: Params, t_brake_s: float) -> float:
    """The heat fade's factor on the friction at time t (1 before the brake)."""
    if p.fade == 0.0 or t <= t_brake_s:
        return 1.0
    return 1.0 - p.fade * (1.0 - math.exp(-(t - t_brake_s) / p.fade_tau_s))


def ring_rates(dth: float, wr: float, z: float, ww: float, v: float, fz: float, p: Params,
               abs_wr: float, fade: float = 1.0) -> tuple[float, float, float]:
    """(ż, ω̇_r, μ) of the ring on the drum; ``abs_wr`` is the value used for |ω_r| in the bristle
    equation (the simulation passes |ω_r|, the linearisation its equilibrium value 0)."""
    vr = v - p.R * wr
    zd, mu = FRICTION_LAWS[p.law](vr, z, abs_wr, p, fade)
    wrd = (fz * p.R * mu - p.KT * dth - p.CT * (wr - ww)) / p.Jr
    return zd, wrd, mu


def hub_accel(dth: float, wr: float, thw: float, ww: float, p: Params) -> float:
    return (p.KT * dth + p.CT * (wr - ww) - p.KST * thw - p.CST * ww) / p.Jw


def locked_rhs(x, v: float, p: Params, abs_wr: float | None = None, fade: float = 1.0) -> np.ndarray:
    """The locked model at a frozen drum speed, in MODEL.md's states: (θ_r, ω_r, z[, θ_w, ω_w]).
    ``abs_wr`` None: the nonlinear |ω_r|; a number: that value in its place (the linearisation)."""
    thr, wr, z = x[0], x[1], x[2]
    thw, ww = (x[3], x[4]) if len(x) == 5 else (0.0, 0.0)
    zd, wrd, _ = ring_rates(thr - thw, wr, z, ww, v, p.Fz, p, abs(wr) if abs_wr is None else abs_wr, fade)
    if len(x) == 3:
        return np.array([wr, wrd, zd])
    return np.array([wr, wrd, zd, ww, hub_accel(thr - thw, wr, thw, ww, p)])


def equilibrium(v: float, p: Params, fade: float = 1.0) -> np.ndarray:
    torque = p.Fz * p.R * mu_eq(v, p, fade)
    z = z_eq(v, p, fade)
    if p.rigid:
        return np.array([torque / p.KT, 0.0, z])
    thw = torque / p.KST
    return np.array([thw + torque / p.KT, 0.0, z, thw, 0.0])


def jacobian(v: float, p: Params, fade: float = 1.0) -> np.ndarray:
    """Central differences of ``locked_rhs`` at the equilibrium, |ω_r| held at its equilibrium
    value 0 in every evaluation: the κR|ω_r|z term's derivative is 0 (MODEL.md). The same for every
    friction law (its internal state in z's place)."""
    x0 = equilibrium(v, p, fade)
    n = x0.size
    steps = np.array([1e-7, 1e-7, max(1e-9, 1e-6 * abs(x0[2])), 1e-7, 1e-7])[:n]
    jac = np.empty((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = steps[j]
        jac[:, j] = (locked_rhs(x0 + e, v, p, 0.0, fade) - locked_rhs(x0 - e, v, p, 0.0, fade)) / (2 * steps[j])
    return jac


def growth(v: float, p: Params, fade: float = 1.0) -> tuple[float, float]:
    """(σ, frequency [Hz]) of the least-stable oscillatory eigenvalue of the locked model at speed v
    (the law's own real eigenvalues, a fast relaxation, are not the torsional mode's)."""
    lam = np.linalg.eigvals(jacobian(v, p, fade))
    osc = np.abs(lam.imag) > 1e-6
    cand = lam[osc] if osc.any() else lam
    k = int(np.argmax(cand.real))
    return float(cand[k].real), float(abs(cand[k].imag) / (2 * math.pi))


def crossings(p: Params, lo: float = 0.05, hi: float = 30.0, dv: float = 0.01,
              fade: float = 1.0) -> tuple[list[float], float | None]:
    """(every zero of σ(v) in [lo, hi], ascending; v*: the highest with σ > 0 just below, or None)."""
    vs = np.arange(lo, hi + 0.5 * dv, dv)
    sig = np.array([growth(float(v), p, fade)[0] for v in vs])
    zeros, vstar = [], None
    for i in np.nonzero(np.sign(sig[:-1]) != np.sign(sig[1:]))[0]:
        a, b = float(vs[i]), float(vs[i + 1])
        root = a if sig[i] == 0 else brentq(lambda v: growth(v, p, fade)[0], a, b, xtol=1e-9)
        zeros.append(root)
        if sig[i] > 0 > sig[i + 1]:
            vstar = root
    return zeros, vstar


def simulate_frozen(p: Params, v: float, t_end: float, perturb: float = 1e-4, max_step: float = 1e-3):
    """The nonlinear locked model at a frozen drum speed from its equilibrium with ω_r += perturb:
    (t, ω_r) of solve_ivp (the |ω_r| term as it is, not linearised)."""
    x0 = equilibrium(v, p)
    x0[1] += perturb
    sol = solve_ivp(lambda t, x: locked_rhs(x, v, p), (0.0, t_end), x0, method="LSODA", rtol=1e-9, atol=1e-12,
                    max_step=max_step, dense_output=True)
    t = np.arange(0.0, t_end, 1e-4)
    return t, sol.sol(t)[1]


# ---------------------------------------------------------------------------------------------
# a case: the test and the sensors

@dataclass(frozen=True)
class Sensors:
    ring_hz: float = 1000.0
    ring_noise: float = 0.02  # rad/s, 1 sigma
    ring_lpf_hz: float | None = None  # first-order low-pass corner
    ring_latency_s: float = 0.0
    hub_hz: float = 500.0
    hub_noise: float = 0.02  # rad/s (none with teeth)
    hub_teeth: int | None = None  # a toothed wheel with this many teeth a revolution
    drum_hz: float = 200.0
    drum_noise: float = 0.003  # m/s
    load_hz: float = 100.0
    load_noise: float = 3.0  # N
    brake_hz: float = 100.0
    brake_noise: float = 1.5  # Nm
    jitter_s: float = 25e-6
    drop: float = 0.002

    def describe(self) -> str:
        out = [f"ring {self.ring_hz:g} Hz"]
        if self.ring_noise != Sensors.ring_noise:
            out.append(f"ring noise {self.ring_noise:g} rad/s")
        if self.ring_lpf_hz:
            out.append(f"ring low-pass {self.ring_lpf_hz:g} Hz")
        if self.ring_latency_s:
            out.append(f"ring latency {1e3 * self.ring_latency_s:g} ms")
        if self.hub_teeth:
            out.append(f"hub toothed wheel {self.hub_teeth} teeth")
        return ", ".join(out)


@dataclass(frozen=True)
class Case:
    name: str
    p: Params = field(default_factory=Params)
    v0: float = 10.0
    lock: str = "exp"  # "exp": exponential approach of time constant tau_s; "const": constant deceleration
    tau_s: float = 0.05  # exp: the time constant; const: the time from the apply to the stop
    brake_nm: float = 0.0  # the clamp torque commanded; 0: 2.2 F_z R μ_s (well above what the tire transmits)
    overshoot: bool = False  # the brake actuator second order (25 % overshoot) instead of first order
    sensors: Sensors = field(default_factory=Sensors)
    seed: int = 1
    t_brake_s: float = 0.5
    tail_s: float = 0.8
    ripple_n: float = 10.0  # load ripple amplitude
    ripple_hz: float = 0.8

    @property
    def lock_model(self) -> str:
        return (f"exponential approach, tau {1e3 * self.tau_s:g} ms" if self.lock == "exp"
                else f"constant deceleration to an abrupt stop in {1e3 * self.tau_s:g} ms")


@dataclass
class Trajectory:
    t: np.ndarray  # the fine grid, from 0 (the log's nominal start)
    wr: np.ndarray
    ww: np.ndarray
    hub_angle: np.ndarray  # the hub's total angle (for a toothed wheel)
    v: np.ndarray
    fz: np.ndarray
    brake: np.ndarray
    t_lock: float  # the release
    t_stop: float
    v_lock: float
    peak_ring_after_lock: float  # max |ω_r| from 50 ms after the release to the stop


def load_n(case: Case, t):
    return case.p.Fz + case.ripple_n * np.sin(2 * np.pi * case.ripple_hz * np.asarray(t))


def brake_torque(case: Case, t) -> np.ndarray:
    s = np.maximum(np.asarray(t, float) - case.t_brake_s, 0.0)
    if case.overshoot:
        zeta, wn = 0.4, 2 * np.pi * 14.0
        wd = wn * math.sqrt(1 - zeta**2)
        resp = 1 - np.exp(-zeta * wn * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * s))
    else:
        resp = 1 - np.exp(-s / 0.012)
    cmd = case.brake_nm or round(2.2 * case.p.Fz * case.p.R * case.p.mus, -1)
    return cmd * resp


def _hub_motion(case: Case):
    """(speed(t), angle(t), t_release, speed at the release) of the braked hub."""
    w0 = case.v0 / case.p.R
    tb, tau = case.t_brake_s, case.tau_s
    th0 = w0 * tb
    if case.lock == "exp":
        def speed(t):
            return w0 * math.exp(-(t - tb) / tau)

        def angle(t):
            return th0 + w0 * tau * (1 - np.exp(-(np.asarray(t) - tb) / tau))

        return speed, angle, tb + tau * math.log(w0 / LOCK_RADPS), LOCK_RADPS
    decel = w0 / tau

    def speed(t):
        return max(w0 - decel * (t - tb), 0.0)

    def angle(t):
        s = np.asarray(t) - tb
        return th0 + w0 * s - 0.5 * decel * s**2

    return speed, angle, tb + tau, 0.0


def _braked_phase(case: Case, speed, t_release: float):
    p = case.p

    def rhs(t, y):
        d, wr, z, v = y.tolist()
        ww = speed(t)
        fz = p.Fz + case.ripple_n * math.sin(2 * math.pi * case.ripple_hz * t)
        zd, wrd, mu = ring_rates(d, wr, z, ww, v, fz, p, abs(wr), fade_at(t, p, case.t_brake_s))
        return [wr - ww, wrd, zd, -mu * fz / p.M]

    # rolling freely: no slip, no friction (rate-and-state: the state of steady sliding at v0)
    z0 = p.rs_dc / case.v0 if p.law == "rate_state" else 0.0
    y0 = [0.0, case.v0 / p.R, z0, case.v0]
    return solve_ivp(rhs, (case.t_brake_s, t_release), y0, method="LSODA", rtol=1e-8, atol=1e-10,
                     max_step=MAX_STEP_S, dense_output=True)


def locked_phase_rhs(case: Case, drum_free: bool = True):
    """The simulation's right-hand side after the release, states (δ = θ_r − θ_w, ω_r, z, θ_w, ω_w, v);
    the drum held (v̇ = 0) when not ``drum_free``."""
    p = case.p

    def rhs(t, y):
        d, wr, z, thw, ww, v = y.tolist()
        fz = p.Fz + case.ripple_n * math.sin(2 * math.pi * case.ripple_hz * t)
        zd, wrd, mu = ring_rates(d, wr, z, ww, v, fz, p, abs(wr), fade_at(t, p, case.t_brake_s))
        wwd = 0.0 if p.rigid else hub_accel(d, wr, thw, ww, p)
        return [wr - ww, wrd, zd, ww, wwd, -mu * fz / p.M if drum_free else 0.0]

    return rhs


def _locked_phase(case: Case, y0, t0: float, drum_free: bool, t_end: float | None):
    """From the release to the drum's stop (drum_free) or the tail's end (the drum held at 0)."""
    rhs = locked_phase_rhs(case, drum_free)

    def stopped(t, y):
        return y[5] - STOP_MPS

    stopped.terminal, stopped.direction = True, -1
    return solve_ivp(rhs, (t0, t0 + 120.0 if t_end is None else t_end), y0, method="LSODA", rtol=1e-8,
                     atol=1e-10, max_step=MAX_STEP_S, dense_output=True, events=stopped if drum_free else None)


def simulate(case: Case) -> Trajectory:
    p = case.p
    speed, angle, t_rel, w_rel = _hub_motion(case)
    braked = _braked_phase(case, speed, t_rel)
    d, wr, z, v = braked.y[:, -1]
    y0 = [d, wr, z, 0.0, 0.0 if p.rigid else w_rel, v]
    locked = _locked_phase(case, y0, t_rel, True, None)
    if locked.status != 1:
        raise RuntimeError(f"{case.name}: the drum did not stop ({locked.message})")
    t_stop = float(locked.t_events[0][0])
    y1 = locked.y_events[0][0].copy()
    y1[5] = 0.0
    t_end = t_stop + case.tail_s
    tail = _locked_phase(case, y1, t_stop, False, t_end)
    t = np.arange(0.0, t_end, 1.0 / GRID_HZ)
    wr_g, ww_g, v_g = np.full(t.size, case.v0 / p.R), np.full(t.size, case.v0 / p.R), np.full(t.size, case.v0)
    ang = case.v0 / p.R * t
    m = (t >= case.t_brake_s) & (t <= t_rel)
    yb = braked.sol(t[m])
    wr_g[m], v_g[m], ang[m] = yb[1], yb[3], angle(t[m])
    ww_g[m] = [speed(x) for x in t[m]]
    th_rel = float(angle(t_rel))
    for sol, lo, hi in ((locked, t_rel, t_stop), (tail, t_stop, t_end)):
        m = (t > lo) & (t <= hi)
        y = sol.sol(t[m])
        wr_g[m], ww_g[m], v_g[m], ang[m] = y[1], y[4], y[5], th_rel + y[3]
    after = (t > t_rel + 0.05) & (t <= t_stop)
    return Trajectory(t, wr_g, ww_g, ang, v_g, load_n(case, t), brake_torque(case, t), t_rel, t_stop,
                      float(braked.y[3, -1]), float(np.max(np.abs(wr_g[after]))) if after.any() else 0.0)


# ---------------------------------------------------------------------------------------------
# sensors, frames, files

@dataclass
class Channel:
    t: np.ndarray  # the sample instants [s from the nominal start]
    value: np.ndarray  # what the sensor reads, in the DBC's unit, clipped to its range
    stamp: np.ndarray  # the frames' timestamps (jittered), absolute
    kept: np.ndarray  # False: the frame was dropped


def _low_pass(t: np.ndarray, x: np.ndarray, fc: float) -> np.ndarray:
    a = math.exp(-2 * math.pi * fc * (t[1] - t[0]))
    y = np.empty_like(x)
    acc = float(x[0])
    for i, xi in enumerate(x.tolist()):  # exact first-order step on the fine grid
        acc = a * acc + (1 - a) * xi
        y[i] = acc
    return y


def _instants(t_end: float, hz: float, offset: float) -> np.ndarray:
    return offset + np.arange(0.0, t_end - offset, 1.0 / hz)


def _hub_reading(s: Sensors, tr: Trajectory, ts: np.ndarray, rng) -> np.ndarray:
    if s.hub_teeth:
        tooth = 2 * math.pi / s.hub_teeth
        dt = 1.0 / s.hub_hz
        now = np.floor(np.interp(ts, tr.t, tr.hub_angle) / tooth)
        before = np.floor(np.interp(ts - dt, tr.t, tr.hub_angle, left=0.0) / tooth)
        return (now - before) * tooth / dt
    return np.interp(ts, tr.t, tr.ww) + s.hub_noise * rng.standard_normal(ts.size)


def sensor_readings(case: Case, tr: Trajectory, rng) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """channel -> (sample instants, readings in SI units, unclipped)."""
    s = case.sensors
    t_end = float(tr.t[-1])
    ring = tr.wr if not s.ring_lpf_hz else _low_pass(tr.t, tr.wr, s.ring_lpf_hz)
    out = {}
    ts = _instants(t_end, s.ring_hz, 0.0)
    out["ring"] = (ts, np.interp(ts - s.ring_latency_s, tr.t, ring) + s.ring_noise * rng.standard_normal(ts.size))
    ts = _instants(t_end, s.hub_hz, 1.3e-4)
    out["hub"] = (ts, _hub_reading(s, tr, ts, rng))
    ts = _instants(t_end, s.drum_hz, 3.7e-4)
    out["drum"] = (ts, np.interp(ts, tr.t, tr.v) + s.drum_noise * rng.standard_normal(ts.size))
    ts = _instants(t_end, s.load_hz, 6.1e-4)
    out["load"] = (ts, np.interp(ts, tr.t, tr.fz) + s.load_noise * rng.standard_normal(ts.size))
    ts = _instants(t_end, s.brake_hz, 8.3e-4)
    out["brake"] = (ts, np.interp(ts, tr.t, tr.brake) + s.brake_noise * rng.standard_normal(ts.size))
    return out


def channels(case: Case, tr: Trajectory) -> dict[str, Channel]:
    """Every channel's samples in the DBC's units (clipped to its range), jittered stamps, drops."""
    rng = np.random.default_rng(case.seed)
    s = case.sensors
    out = {}
    for name, (ts, x) in sensor_readings(case, tr, rng).items():
        _, _, factor, (lo, hi), _ = SIGNALS[name]
        value = np.clip(x * factor, lo, hi)
        stamp = EPOCH + ts + s.jitter_s * rng.standard_normal(ts.size)
        out[name] = Channel(ts, value, stamp, rng.random(ts.size) >= s.drop)
    return out


def frames(db, chans: dict[str, Channel]) -> list:
    import can

    out = []
    for name, ch in chans.items():
        msg_name, sig, *_ = SIGNALS[name]
        msg = db.get_message_by_name(msg_name)
        for k in np.nonzero(ch.kept)[0].tolist():
            payload = {sig: float(ch.value[k])}
            if name == "ring":
                payload["RingSeq"] = k % 256
            data = db.encode_message(msg.frame_id, payload)
            out.append(can.Message(timestamp=float(ch.stamp[k]), arbitration_id=msg.frame_id, data=data,
                                   is_extended_id=False, dlc=8))
    out.sort(key=lambda m: m.timestamp)
    return out


def write_blf(path: Path, msgs: list) -> None:
    import can

    tmp = path.with_name(path.name + ".part")
    with can.BLFWriter(str(tmp)) as w:
        for m in msgs:
            w.on_message_received(m)
    os.replace(tmp, path)


def _toml(items: dict) -> str:
    def fmt(x):
        return f'"{x}"' if isinstance(x, str) else repr(float(x))

    return "".join(f"{k} = {fmt(v)}\n" for k, v in items.items())


def nearest_lugre(p: Params) -> Params:
    """The LuGre tire file a lab would write for a tire whose friction follows another law: MODEL.md's
    Stribeck curve (mu_s, mu_c, v_s, alpha) least-squares fitted to the law's steady sliding friction
    over 0.3-15 m/s (cold: no heat fade), the bristle constants the defaults. Its own parameters where
    the law is LuGre with MODEL.md's curve."""
    import dataclasses

    from scipy.optimize import least_squares

    if p.law == "lugre" and p.shape == "exp":
        return dataclasses.replace(p, fade=0.0)
    v = np.geomspace(0.3, 15.0, 80)
    target = np.array([mu_eq(float(x), dataclasses.replace(p, fade=0.0)) - p.s2 * x for x in v])

    def miss(q):
        mus, muc, vs, alpha = q
        return muc + (mus - muc) * np.exp(-np.abs(v / vs) ** alpha) - target

    q = least_squares(miss, [target.max(), target.min(), 5.0, 1.0],
                      bounds=([0.05, 0.05, 0.3, 0.3], [3.0, 3.0, 50.0, 3.0])).x
    return dataclasses.replace(p, law="lugre", shape="exp", fade=0.0, mus=float(q[0]), muc=float(q[1]),
                               vs=float(q[2]), alpha=float(q[3]))


def tire_toml(case: Case) -> str:
    p = nearest_lugre(case.p)
    return _toml({"name": case.name, "kt_nm_per_rad": p.KT, "ct_nms_per_rad": p.CT, "jr_kgm2": p.Jr, "radius_m": p.R,
                  "patch_length_m": p.L, "kappa_rule": "uniform", "sigma0_per_m": p.s0, "sigma1_s_per_m": p.s1,
                  "sigma2_s_per_m": p.s2, "mu_s": p.mus, "mu_c": p.muc, "vs_mps": p.vs, "alpha": p.alpha})


def rig_toml(case: Case) -> str:
    p = case.p
    susp = {} if p.rigid else {"kst_nm_per_rad": p.KST, "cst_nms_per_rad": p.CST, "jw_kgm2": p.Jw}
    return _toml({"name": f"indep-rig-{p.suspension}", "suspension": p.suspension, **susp, "drum_mass_kg": p.M,
                  "normal_load_n": p.Fz})


def truth(case: Case, tr: Trajectory, t0_log: float) -> dict:
    """The truth sidecar; times in seconds from the log's first frame (t0_log, nominal seconds)."""
    p = case.p
    if p.fade:
        zeros, vstar = _faded_crossings(case, tr)
    else:
        zeros, vstar = crossings(p)
    params = {k: float(getattr(p, k)) for k in ("KT", "CT", "KST", "CST", "Jr", "Jw", "R", "L", "Fz", "s0", "s1", "s2",
                                         "mus", "muc", "vs", "alpha")}
    # another law's "mu_s, mu_c, v_s, alpha": those of the nearest LuGre curve (what a fit within
    # MODEL.md's family can at best find); its own parameters beside them
    near = nearest_lugre(p)
    params.update({k: float(getattr(near, k)) for k in ("mus", "muc", "vs", "alpha")}, law=p.law, shape=p.shape,
                  fade=p.fade, law_mus=p.mus, law_muc=p.muc, law_vs=p.vs, law_alpha=p.alpha)
    if p.rigid:
        params.update(KST=None, CST=None, Jw=None)
    return {"name": case.name, "v_star_mps": vstar, "crossings_mps": zeros, "lock_time_s": tr.t_lock - t0_log,
            "suspension": p.suspension, "stop_time_s": tr.t_stop - t0_log, "v0_mps": case.v0, "M_kg": p.M,
            "params": {**params, "kappa_rule": "7/6L"}, "v_lock_mps": tr.v_lock, "brake_time_s": case.t_brake_s - t0_log,
            "lock_model": case.lock_model, "sensors": case.sensors.describe(), "seed": case.seed,
            "peak_ring_after_lock_radps": tr.peak_ring_after_lock,
            "lock_time_note": "time (s from the log's first frame) when the braked hub was released onto the "
                              f"suspension: exp, the hub at {LOCK_RADPS} rad/s; const, the hub at 0",
            "generator": "bench/indep_sim.py"}


def _faded_crossings(case: Case, tr: Trajectory) -> tuple[list[float], float | None]:
    """v* of a friction that fades during the event: the drum speed at the time it equals the Hopf
    speed of the friction as faded then (bisection in time over the locked phase)."""
    p = case.p

    def vstar_at(t: float) -> float | None:
        return crossings(p, lo=0.3, hi=30.0, dv=0.02, fade=fade_at(t, p, case.t_brake_s))[1]

    def gap(t: float) -> float:
        vs = vstar_at(t)
        return float(np.interp(t, tr.t, tr.v)) - (0.0 if vs is None else vs)

    lo, hi = tr.t_lock, tr.t_stop
    if gap(lo) < 0:
        return [], vstar_at(lo)  # unstable from the release on: the faded v* then
    if gap(hi) > 0:
        return [], None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    vs = vstar_at(0.5 * (lo + hi))
    return ([] if vs is None else [vs]), vs


def _load_db():
    import cantools

    return cantools.database.load_string(DBC, database_format="dbc")


def write_case(case: Case, folder: Path, db=None) -> dict[str, Channel]:
    """The case's four files in ``folder``; returns its channels (what the frames carry)."""
    folder = Path(folder)
    db = db or _load_db()
    tr = simulate(case)
    chans = channels(case, tr)
    msgs = frames(db, chans)
    t0_log = msgs[0].timestamp - EPOCH
    # each file written whole under a temporary name, then renamed: a run cut short (Ctrl-C, a test's
    # timeout) leaves no half-written file that a later run of the kept corpus would count as written
    _write_whole(folder / f"{case.name}.tire.toml", tire_toml(case))
    _write_whole(folder / f"{case.name}.rig.toml", rig_toml(case))
    write_blf(folder / f"{case.name}.blf", msgs)
    _write_whole(folder / f"{case.name}.truth.json", json.dumps(truth(case, tr, t0_log), indent=1))
    return chans


def _write_whole(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------
# the matrix and the corpus

def _c(name, kt, ct, mu, kst, fz, m, v0, lock, tau, seed, sensors=None, **kw) -> Case:
    rigid = kst == "rigid"
    p = Params(KT=float(kt), CT=ct, mus=mu[0], muc=mu[1], KST=9400.0 if rigid else float(kst), Fz=float(fz),
               M=float(m), suspension="rigid" if rigid else "compliant")
    return Case(name, p, float(v0), lock, tau, sensors=sensors or Sensors(), seed=seed, **kw)


def matrix() -> list[Case]:
    """15 cases: K_T 5000-30000, C_T 1.0-2.5, the three friction pairs, K_ST 5000-20000 or rigid,
    F_z 1800-3200 N, M 300-700 kg, v0 8-16 m/s, exponential locks (10/50/150 ms) and abrupt ones,
    and the sensor variants. v*: inside the test's speeds in most, above the lock speed in two
    (i09, i11), below 1 m/s or none in two (i07, i08)."""
    s = Sensors
    return [
        _c("i01_kt5000_exp10_v12", 5000, 1.5, (1.0, 0.6), 9400, 2100, 400, 12, "exp", 0.010, 101),
        _c("i02_kt8000_exp50_ring2k", 8000, 1.5, (1.0, 0.6), 9400, 2100, 350, 10, "exp", 0.050, 102,
           s(ring_hz=2000.0)),
        _c("i03_kt12000_exp150_teeth1024", 12000, 1.8, (1.0, 0.6), 9400, 2400, 500, 10, "exp", 0.150, 103,
           s(hub_teeth=1024), t_brake_s=0.4),
        _c("i04_kt12000_const60_lpf60", 12000, 1.2, (0.9, 0.5), 5000, 2100, 300, 8, "const", 0.060, 104,
           s(ring_lpf_hz=60.0, ring_latency_s=0.004)),
        _c("i05_kt20000_const100_noisy", 20000, 2.0, (1.0, 0.6), 12000, 2800, 600, 14, "const", 0.100, 105,
           s(ring_noise=0.08), overshoot=True),
        _c("i06_kt25000_exp50_ring500", 25000, 1.5, (1.1, 0.75), 20000, 2100, 450, 9, "exp", 0.050, 106,
           s(ring_hz=500.0)),
        _c("i07_kt30000_exp10_low", 30000, 2.0, (1.1, 0.75), 5000, 2100, 400, 10, "exp", 0.010, 107),
        _c("i08_kt30000_const40_none", 30000, 2.5, (1.1, 0.75), 5000, 1800, 350, 9, "const", 0.040, 108,
           s(ring_lpf_hz=80.0, ring_latency_s=0.002)),
        _c("i09_kt6000_fz3200_above", 6000, 1.0, (0.9, 0.5), 7000, 3200, 550, 9, "exp", 0.050, 109, overshoot=True),
        _c("i10_rigid_kt10000_ct25", 10000, 2.5, (1.0, 0.6), "rigid", 1800, 350, 10, "exp", 0.050, 110,
           s(hub_teeth=2000)),
        _c("i11_rigid_kt20000_above", 20000, 1.5, (1.0, 0.6), "rigid", 2100, 400, 10, "const", 0.040, 111,
           s(ring_hz=2000.0, ring_noise=0.05)),
        _c("i12_kt18000_exp50_v16", 18000, 1.6, (0.9, 0.5), 15000, 2000, 500, 16, "exp", 0.050, 112, t_brake_s=0.6),
        _c("i13_kt9000_ks20000_v16", 9000, 2.2, (1.1, 0.75), 20000, 3000, 700, 16, "exp", 0.010, 113,
           s(ring_lpf_hz=40.0, ring_latency_s=0.003), overshoot=True),
        _c("i14_kt28000_exp150_lpf50", 28000, 1.8, (0.9, 0.5), 9400, 2500, 600, 10, "exp", 0.150, 114,
           s(ring_lpf_hz=50.0, ring_hz=500.0)),
        _c("i15_kt10000_const80_fz3200", 10000, 1.6, (1.0, 0.6), 9400, 3200, 650, 12, "const", 0.080, 115,
           s(hub_teeth=1024, ring_noise=0.05)),
        *law_matrix(),
    ]


def law_matrix() -> list[Case]:
    """Friction laws LuGre with MODEL.md's curve cannot represent, each given the nearest LuGre tire
    file (``nearest_lugre``), and the LuGre cases that strain the estimator: a soft bristle (the
    kappa R |omega_r| z term), a high load with an abrupt lock (a large oscillation), another
    Stribeck shape. Truth from each law's own Jacobian."""
    import dataclasses

    def law(case: Case, **kw) -> Case:
        return dataclasses.replace(case, p=dataclasses.replace(case.p, **kw))

    return [
        law(_c("l01_relax_kt10000", 10000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.050, 201), law="relax"),
        law(_c("l02_elastoplastic_kt8000", 8000, 1.4, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.030, 202),
            law="elastoplastic"),
        law(_c("l03_rate_state_kt12000", 12000, 1.6, (1.0, 0.6), 9400, 2100, 450, 10, "exp", 0.050, 203),
            law="rate_state"),
        law(_c("l04_heat_fade30_kt10000", 10000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.050, 204), fade=0.3),
        _c("l05_never_weakens", 10000, 1.5, (0.8, 0.8), 9400, 2100, 400, 10, "exp", 0.050, 205),
        law(_c("l06_stribeck_rational_kt10000", 10000, 1.5, (1.0, 0.6), 9400, 2100, 400, 12, "exp", 0.050, 206),
            shape="gauss_rational"),
        law(_c("l07_soft_bristle_s0_100", 10000, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.050, 207), s0=100.0),
        _c("l08_large_fz3600_abrupt", 7000, 3.5, (1.0, 0.6), 9400, 3600, 600, 12, "const", 0.020, 208),
        law(_c("l09_stribeck_alpha2_kt9000", 9000, 1.5, (1.0, 0.6), 9400, 2100, 400, 12, "exp", 0.050, 209),
            alpha=2.0, vs=6.0),
    ]


FILES = (".blf", ".tire.toml", ".rig.toml", ".truth.json")


def _up_to_date(folder: Path, name: str) -> bool:
    mine = Path(__file__).stat().st_mtime
    paths = [folder / f"{name}{ext}" for ext in FILES]
    return all(p.exists() and p.stat().st_mtime > mine for p in paths)


def _write_text(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def write_shared(out_dir) -> Path:
    """The folder (made if absent) with the shared DBC and channel map."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    _write_text(folder / DBC_NAME, DBC)
    _write_text(folder / "channels.toml", CHANNELS)
    return folder


def _write_one(args) -> str:
    case, folder = args
    write_case(case, folder)
    return case.name


def generate(out_dir, only=None, workers: int | None = None, force: bool = False) -> Path:
    """The corpus in ``out_dir`` (made if absent): the shared DBC and channel map, and every case of
    ``matrix()`` (or those named in ``only``) not already there and newer than this script. Processes
    that generate into the same folder (the test suite's workers, a bench beside them) take turns
    a case at a time (a lock file in it): each case is written once and never read half-written,
    and a process that needs one case waits for at most one other's."""
    cases = [c for c in matrix() if only is None or c.name in only]
    if only is not None and len(cases) != len(set(only)):
        unknown = sorted(set(only) - {c.name for c in cases})
        raise SystemExit(f"indep_sim: no such case(s): {', '.join(unknown)}")
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    with _turn(folder):
        write_shared(folder)
    n = min(len(cases), workers or os.cpu_count() or 1)
    if n <= 1:
        for c in cases:
            with _turn(folder):
                if force or not _up_to_date(folder, c.name):
                    _write_one((c, folder))
        return folder
    import multiprocessing as mp

    with _turn(folder):  # a bench's pool: the whole set in one turn
        todo = [c for c in cases if force or not _up_to_date(folder, c.name)]
        with ProcessPoolExecutor(max(1, min(n, len(todo))), mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_write_one, [(c, folder) for c in todo]))
    return folder


@contextlib.contextmanager
def _turn(folder: Path):
    """The folder's lock, held while the block runs (released when its file closes)."""
    import fcntl

    with open(folder / ".generating.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _table(folder: Path) -> str:
    rows = [f"{'case':30s} {'K_T':>6s} {'C_T':>4s} {'K_ST':>6s} {'F_z':>5s} {'M':>4s} {'v0':>3s} {'lock':12s} "
            f"{'v* [m/s]':>8s} {'v_lock':>6s} {'peak':>5s}  sensors"]
    for c in matrix():
        f = folder / f"{c.name}.truth.json"
        if not f.exists():
            continue
        t = json.loads(f.read_text())
        vs = "none" if t["v_star_mps"] is None else f"{t['v_star_mps']:.3f}"
        kst = "rigid" if c.p.rigid else f"{c.p.KST:.0f}"
        lock = f"{c.lock} {1e3 * c.tau_s:g} ms"
        rows.append(f"{c.name:30s} {c.p.KT:6.0f} {c.p.CT:4.1f} {kst:>6s} {c.p.Fz:5.0f} {c.p.M:4.0f} {c.v0:3.0f} {lock:12s} "
                    f"{vs:>8s} {t['v_lock_mps']:6.2f} {t['peak_ring_after_lock_radps']:5.1f}  {t['sensors']}"
                    + (" (brake overshoot)" if c.overshoot else ""))
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path, help="the corpus folder")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these cases only")
    ap.add_argument("--force", action="store_true", help="rewrite cases that are up to date")
    ap.add_argument("--workers", type=int, help="processes (default: the CPU count)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    generate(args.out, args.only, args.workers, args.force)
    print(_table(args.out))
    print(f"{args.out}: {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
