"""A whole locked-wheel braking test on the dyno, as the rig simulator runs it.

Phases: the drum spins the free-rolling tire up to v0 under speed control and settles;
the dyno switches to road-load (drum mass M); the hub is brought to rest (the *lock model*,
below); the locked wheel is held by the brake and carried by the suspension — compliant
(5-state model) or, on a rig whose file says ``suspension = "rigid"``, fixed (3-state) —
until the drum stops; a short tail at rest.

Assumptions made here (the analysis does not depend on them):

* Before lock the hub rolls freely and the brake's Coulomb torque opposes its rotation,
  regularised as ``T_b tanh(omega_w / eps)``; the suspension's deflection under the brake
  reaction is not modelled while rolling.
* Lock is declared when the hub speed falls to ``lock_speed_radps`` while the brake torque
  exceeds the torque the sidewall transmits. At lock the hub angle is re-referenced (the
  suspension starts undeflected, hub speed 0) and the sidewall twist is kept, so the
  locked model starts away from its equilibrium: that is what excites the oscillation.
  The truth's ``t_lock_s`` is that instant, whatever the lock model: the hub at rest,
  released onto the suspension.
* The brake holds as long as its torque exceeds the torque through the suspension; the
  result says whether that held (``brake_held``).

Lock models (``RigTestPlan.lock_model``, the registry ``LOCK_MODELS``), all starting at
``t_brake`` (``brake_delay_s`` after the switch to road-load):

* ``brake`` (default): the brake torque (``brake_shape``: ramp, step, exponential up to
  ``brake_max_nm``) on the free hub, as above.
* ``kinematic``: the hub is braked kinematically: its speed is imposed,
  ``omega_w = omega_0 exp(-(t - t_brake) / lock_tau_s)``, whatever the sidewall's torque (a
  brake stiff enough to impose it: the foreign corpus's model); the ring is driven through the
  sidewall meanwhile; released when the hub reaches ``lock_speed_radps``. Realised in the
  kernel's compliant-hub mode with K_ST = 0, C_ST = J / tau and a hub inertia J = 1e12 kg m^2
  (``IMPOSED_JW_KGM2``: the sidewall's torque changes such a hub's speed by < 1e-9 rad/s per
  second, far under the solver's tolerance), so that ``d omega_w/dt = -omega_w / tau``. The
  truth's brake torque (what the brake channels read) is ``brake_max_nm`` from the onset on, the
  brake applied in full (as the foreign corpus's pressure channel): the torque it would take to
  impose the motion on the real hub, ``T_T + C_T (omega_r - omega_w) + J_w omega_w / tau``, is not
  modelled (it turns negative wherever the swinging ring drives the hub, which no brake can do).
* ``decel``: the hub decelerates at the constant ``hub_decel_radps2`` (imposed the same way,
  in the free-hub mode: brake torque ``J a tanh(omega_w / eps)`` with eps = lock speed / 20, so
  ``tanh`` is 1 to 1e-17 above it) to an abrupt stop at ``lock_speed_radps``; the truth's brake
  torque is ``brake_max_nm`` from the onset, as for ``kinematic``. A sharp lock (a large rate)
  leaves the ring swinging by several rad/s.
* ``stiction``: the brake as in ``brake`` until the hub stops; the pads then stick. The torque
  they pass from the hub to the suspension, ``T_pad = K_ST theta_w + C_ST omega_w`` (the
  sidewall's torque less the hub's inertia torque; on a rigid rig the sidewall's own,
  ``T_T + C_T omega_r``), is checked at every truth sample: where ``|T_pad|`` exceeds
  ``static_brake_torque_nm`` the pads slip, the hub turns freely against the kinetic brake
  torque (the brake shape's, the suspension's deflection not modelled, as before the lock)
  until its speed in the slip's direction falls to ``lock_speed_radps`` (found at the truth's
  sample rate), and sticks again with the suspension deflected by the kinetic torque (a
  massless knuckle in balance: ``theta_w = T_b / K_ST``). The static torque must exceed
  ``brake_max_nm`` (static friction above kinetic: else every re-stick would slip at once).
  ``brake_held`` is False when the pads slipped; ``slips_s`` lists (slip, re-stick) times.
* ``overshoot``: the brake torque is the second-order step response to ``brake_max_nm``
  (natural frequency ``brake_natural_hz``, damping from the overshoot ``brake_overshoot``:
  zeta = -ln(OS) / sqrt(pi^2 + ln(OS)^2), 20 % -> 0.456) on the free hub; the kernel has no
  such shape, so it is held over each truth sample interval at its mid-interval value (a
  zero-order hold) and each interval integrated on its own; ``brake_shape`` is not used.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import kernel as k
from .errors import ArgumentError, SimulationError
from .params import Rig, Tire
from .rosenbrock import STATUS_MESSAGES, integrate
from .simulate import DEFAULT_ATOL
from .system import Drive, pack

BRAKE_SHAPES = {"ramp": k.TB_RAMP, "step": k.TB_STEP, "exponential": k.TB_EXPONENTIAL}
PHASES = {"spin_up": 0, "settle": 1, "road_load": 2, "braking": 3, "locked": 4, "at_rest": 5}
IMPOSED_JW_KGM2 = 1e12  # the hub inertia that realises an imposed hub speed (module doc)
MAX_SLIPS = 100  # stiction: more slips than this is a brake that cannot hold
SLIP_WINDOW_S = 1.0  # stiction: a slipping hub must stick again within this time


@dataclass(frozen=True, kw_only=True)
class RigTestPlan:
    """How ``run_test`` runs a test: speeds, phase times (s), the brake's shape and torque (N m), the
    sample rate of the truth and the lock model with its parameters."""
    v0_mps: float = 10.0
    spin_up_s: float = 2.0
    settle_s: float = 1.0
    brake_delay_s: float = 0.3  # after the switch to road-load
    brake_rate_nm_per_s: float = 6000.0  # the ramp's slope; the exponential's initial slope
    brake_shape: str = "ramp"  # one of BRAKE_SHAPES
    brake_max_nm: float = 1500.0
    brake: bool = True  # False: a coast-down in road-load with no brake (no event)
    coast_s: float = 3.0  # road-load time of a coast-down
    tail_s: float = 1.0
    sample_rate_hz: float = 2000.0  # of the truth
    lock_speed_radps: float = 0.05
    brake_eps_radps: float = 0.01
    rtol: float = 1e-6
    # how the hub comes to rest (LOCK_MODELS, module doc) and the parameters of each model
    lock_model: str = "brake"
    lock_tau_s: float = 0.06  # kinematic: time constant of the hub's exponential approach
    hub_decel_radps2: float = 100.0  # decel: the hub's constant deceleration
    static_brake_torque_nm: float = 2000.0  # stiction: what the stuck pads hold (> brake_max_nm)
    brake_overshoot: float = 0.2  # overshoot: the second-order response's overshoot (fraction)
    brake_natural_hz: float = 10.0  # overshoot: its natural frequency


@dataclass(frozen=True)
class RigTestTruth:
    """What a simulated test did: the states on ``t_s``, the phases, the brake torque (N m), the load (N),
    the times of switch, brake, lock and rest (s), and whether the brake held."""
    t_s: np.ndarray
    y: np.ndarray  # (n, 6); hub angle is re-referenced at lock
    phase: np.ndarray  # PHASES codes
    brake_torque_nm: np.ndarray
    normal_load_n: float
    t_switch_s: float
    t_brake_s: float | None
    t_lock_s: float | None
    v_lock_mps: float | None
    t_rest_s: float | None
    brake_held: bool
    slips_s: tuple[tuple[float, float], ...] = ()  # stiction: (slip, re-stick) times after the lock


class Approach(NamedTuple):
    """A lock model's braking: the samples up to the lock, the state there, and the brake torque."""
    segments: list  # (t, y, phase, brake torque) from the switch to road-load on
    last: np.ndarray  # the state at lock (before the release onto the suspension)
    t_lock_s: float
    brake_at_lock_nm: float
    brake_of: Callable[[np.ndarray], np.ndarray]  # the brake torque at times after the lock


def _run(p, tab, y0, t0, t1, t_grid, plan, rest_index=-1, rest_level=0.0):
    sel = (t_grid >= t0) & (t_grid <= t1)
    out = np.full((int(sel.sum()), k.NY), np.nan)
    last = np.zeros(k.NY)
    status, t_end, *_ = integrate(t0, t1, y0, p, tab, t_grid[sel], plan.rtol, DEFAULT_ATOL,
                                  1e-5, 5_000_000, rest_index, rest_level, True, out, last)
    if status < 0:
        raise SimulationError(f"integration failed at t = {t_end:.4f} s: {STATUS_MESSAGES[status]}")
    keep = t_grid[sel] <= t_end
    return t_grid[sel][keep], out[keep], last, float(t_end), status


def _braking(t, t_brake):
    return np.where(t < t_brake, PHASES["road_load"], PHASES["braking"])


def _locked_or_fail(status):
    if status != 1:
        raise SimulationError("the wheel never locked (brake too weak for the transmitted torque?)")


def _sidewall_torque(p, tab, y) -> np.ndarray:
    """T_T + C_T (omega_r - omega_w) on the samples: the torque the sidewall passes to the hub."""
    tt = np.array([k.sidewall(d, p[k.KT], tab[0], tab[1], tab[2])[0] for d in y[:, k.TH_R] - y[:, k.TH_W]])
    return tt + p[k.CT] * (y[:, k.W_R] - y[:, k.W_W])


def _approach_brake(p, tab, y0, t_switch, t_brake, t_max, grid, plan, rig) -> Approach:
    p[k.TB_T0] = t_brake
    t, y, last, t_lock, status = _run(p, tab, y0, t_switch, t_max, grid, plan, k.W_W, plan.lock_speed_radps)
    tb = np.array([k.brake_torque(x, p) for x in t])
    _locked_or_fail(status)
    return Approach([(t, y, _braking(t, t_brake), tb)], last, t_lock, k.brake_torque(t_lock, p),
                    lambda ts: np.array([k.brake_torque(x, p) for x in ts]))


def _road_load(p, tab, y0, t_switch, t_brake, grid, plan):
    """Road-load with no brake up to t_brake (the lock models that start there)."""
    t, y, last, _, _ = _run(p, tab, y0, t_switch, t_brake, grid, plan)
    return [(t, y, _braking(t, t_brake), np.zeros(t.size))], last


def _imposed(q, tab, y0, t_brake, t_max, grid, plan, segments) -> Approach:
    """Integrate a hub whose speed the kernel imposes (``q``) until it reaches the lock speed; the
    brake is on in full from the onset (module doc)."""
    t, y, last, t_lock, status = _run(q, tab, y0, t_brake, t_max, grid[grid > t_brake], plan, k.W_W,
                                      plan.lock_speed_radps)
    _locked_or_fail(status)
    segments.append((t, y, np.full(t.size, PHASES["braking"]), np.full(t.size, plan.brake_max_nm)))
    return Approach(segments, last, t_lock, plan.brake_max_nm, lambda ts: np.full(np.size(ts), plan.brake_max_nm))


def _approach_kinematic(p, tab, y0, t_switch, t_brake, t_max, grid, plan, rig) -> Approach:
    p[k.TB_T0] = np.inf
    segments, y = _road_load(p, tab, y0, t_switch, t_brake, grid, plan)
    q = p.copy()
    q[k.SUSP], q[k.KST], q[k.JW], q[k.CST] = k.SUSP_COMPLIANT, 0.0, IMPOSED_JW_KGM2, IMPOSED_JW_KGM2 / plan.lock_tau_s
    return _imposed(q, tab, y, t_brake, t_max, grid, plan, segments)


def _approach_decel(p, tab, y0, t_switch, t_brake, t_max, grid, plan, rig) -> Approach:
    p[k.TB_T0] = np.inf
    segments, y = _road_load(p, tab, y0, t_switch, t_brake, grid, plan)
    q = p.copy()
    q[k.JW], q[k.TB_SHAPE], q[k.TB_T0] = IMPOSED_JW_KGM2, k.TB_STEP, t_brake
    q[k.TB_MAX], q[k.W_EPS] = IMPOSED_JW_KGM2 * plan.hub_decel_radps2, plan.lock_speed_radps / 20.0
    return _imposed(q, tab, y, t_brake, t_max, grid, plan, segments)


def second_order_brake_nm(plan: RigTestPlan, dt_s) -> np.ndarray:
    """The overshoot model's brake torque [Nm] at ``dt_s`` after the brake's onset (0 before)."""
    ln = np.log(plan.brake_overshoot)
    zeta = -ln / np.hypot(np.pi, ln)
    wn = 2.0 * np.pi * plan.brake_natural_hz
    wd, x = wn * np.sqrt(1.0 - zeta * zeta), np.maximum(np.asarray(dt_s, float), 0.0)
    resp = 1.0 - np.exp(-zeta * wn * x) * (np.cos(wd * x) + zeta / np.sqrt(1.0 - zeta * zeta) * np.sin(wd * x))
    return plan.brake_max_nm * resp


def _approach_overshoot(p, tab, y0, t_switch, t_brake, t_max, grid, plan, rig) -> Approach:
    p[k.TB_T0] = np.inf
    segments, y = _road_load(p, tab, y0, t_switch, t_brake, grid, plan)
    q = p.copy()
    q[k.TB_SHAPE] = k.TB_STEP
    ts, ys, t0 = [], [], t_brake
    for t1 in grid[grid > t_brake]:
        if t1 - t0 < 1e-9:  # a grid point at the onset itself (rounding): its state is the onset's
            ts.append(np.array([t1])), ys.append(y[None].copy())
            continue
        q[k.TB_T0], q[k.TB_MAX] = t0, second_order_brake_nm(plan, 0.5 * (t0 + t1) - t_brake)
        t, out, y, t_end, status = _run(q, tab, y, t0, t1, np.array([t1]), plan, k.W_W, plan.lock_speed_radps)
        ts.append(t), ys.append(out)
        if status == 1:
            break
        t0 = t1
    _locked_or_fail(status)
    t, out = np.concatenate(ts), np.concatenate(ys)
    segments.append((t, out, np.full(t.size, PHASES["braking"]), second_order_brake_nm(plan, t - t_brake)))
    brake_of = lambda tt: second_order_brake_nm(plan, np.asarray(tt) - t_brake)  # noqa: E731
    return Approach(segments, y, t_end, float(brake_of(t_end)), brake_of)


def _release(y, hub_angle_rad=0.0):
    """The hub at rest on the suspension: twist kept, hub angle re-referenced, hub speed 0."""
    y = y.copy()
    y[k.TH_R] += hub_angle_rad - y[k.TH_W]
    y[k.TH_W], y[k.W_W] = hub_angle_rad, 0.0
    return y


def _locked(p, tab, y0, t0, t_max, grid, plan, brake_of):
    """The locked wheel until the drum rests (the rigid rig's hub held at 0)."""
    t, y, last, t_rest, status = _run(p, tab, y0, t0, t_max, grid, plan, k.V, 0.0)
    if p[k.SUSP] == k.SUSP_RIGID:
        y[:, k.TH_W] = y[:, k.W_W] = 0.0
        last[k.TH_W] = last[k.W_W] = 0.0
    return t, y, last, t_rest, status, brake_of(t)


def _hold_brake(p, tab, y_lock, ap, t_max, grid, plan, rig):
    t, y, last, t_rest, status, tb_hold = _locked(p, tab, y_lock, ap.t_lock_s, t_max, grid[grid > ap.t_lock_s],
                                                  plan, ap.brake_of)
    through = np.abs(rig.kst_nm_per_rad * y[:, k.TH_W] + rig.cst_nms_per_rad * y[:, k.W_W])
    held = bool(np.all(through <= tb_hold)) and ap.brake_at_lock_nm > 0
    return [(t, y, np.full(t.size, PHASES["locked"]), tb_hold)], last, t_rest, status, held, ()


def _pad_torque(p, tab, y, rig):
    if p[k.SUSP] == k.SUSP_RIGID:
        return _sidewall_torque(p, tab, y)
    return rig.kst_nm_per_rad * y[:, k.TH_W] + rig.cst_nms_per_rad * y[:, k.W_W]


def _hold_stiction(p, tab, y_lock, ap, t_max, grid, plan, rig):
    """Stuck pads on the suspension, slipping wherever |T_pad| > the static torque (module doc)."""
    free = p.copy()
    free[k.SUSP] = k.SUSP_FREE
    segments, slips, y0, t0 = [], [], y_lock, ap.t_lock_s
    for _ in range(MAX_SLIPS):
        t, y, last, t_rest, status, tb = _locked(p, tab, y0, t0, t_max, grid[grid >= t0], plan, ap.brake_of)
        pad = _pad_torque(p, tab, y, rig)
        over = np.flatnonzero(np.abs(pad) > plan.static_brake_torque_nm)
        if over.size == 0:
            segments.append((t, y, np.full(t.size, PHASES["locked"]), tb))
            return segments, last, t_rest, status, not slips, tuple(slips)
        i, s = over[0], np.sign(pad[over[0]])
        segments.append((t[:i], y[:i], np.full(i, PHASES["locked"]), tb[:i]))
        y_slip = y[i].copy()
        if p[k.SUSP] == k.SUSP_RIGID:
            y_slip[k.W_W] = 0.0
        t2, y2, last, t_rest, status = _run(free, tab, y_slip, t[i], min(t[i] + SLIP_WINDOW_S, t_max),
                                            grid[grid >= t[i]], plan, k.V, 0.0)
        stuck = np.flatnonzero(s * y2[1:, k.W_W] <= plan.lock_speed_radps)
        j = stuck[0] + 1 if stuck.size else t2.size
        segments.append((t2[:j], y2[:j], np.full(j, PHASES["braking"]), ap.brake_of(t2[:j])))
        if not stuck.size:
            if status == 1:  # the drum came to rest while the pads slipped
                return segments, last, t_rest, status, False, tuple(slips)
            raise SimulationError(f"the slipping hub did not stick again within {SLIP_WINDOW_S:g} s of t = {t[i]:.3f} s")
        slips.append((float(t[i]), float(t2[j])))
        knuckle = 0.0 if p[k.SUSP] == k.SUSP_RIGID else s * float(ap.brake_of([t2[j]])[0]) / rig.kst_nm_per_rad
        y0, t0 = _release(y2[j], knuckle), float(t2[j])
    raise SimulationError(f"the pads slipped more than {MAX_SLIPS} times: the static brake torque cannot hold the wheel")


@dataclass(frozen=True)
class LockModel:
    """How the hub comes to rest (``approach``) and how the locked wheel is held (``hold``)."""
    approach: Callable[..., Approach]  # road-load and braking up to the hub's rest
    hold: Callable  # the locked wheel until the drum rests


LOCK_MODELS = {
    "brake": LockModel(_approach_brake, _hold_brake),
    "kinematic": LockModel(_approach_kinematic, _hold_brake),
    "decel": LockModel(_approach_decel, _hold_brake),
    "stiction": LockModel(_approach_brake, _hold_stiction),
    "overshoot": LockModel(_approach_overshoot, _hold_brake),
}


def _check(plan: RigTestPlan) -> None:
    if plan.brake_shape not in BRAKE_SHAPES:
        raise SimulationError(f"brake shape {plan.brake_shape!r}: use one of {', '.join(BRAKE_SHAPES)}")
    if plan.lock_model not in LOCK_MODELS:
        raise ArgumentError("lock_model", f"{plan.lock_model!r}: use one of {', '.join(LOCK_MODELS)}")
    positive = {"lock_tau_s": plan.lock_tau_s, "hub_decel_radps2": plan.hub_decel_radps2,
                "brake_natural_hz": plan.brake_natural_hz}
    for name, value in positive.items():
        if not (value > 0 and np.isfinite(value)):
            raise ArgumentError(name, f"must be positive and finite, got {value}")
    if not 0.0 < plan.brake_overshoot < 1.0:
        raise ArgumentError("brake_overshoot", f"must be in (0, 1), got {plan.brake_overshoot}")
    if plan.lock_model == "stiction" and not plan.static_brake_torque_nm > plan.brake_max_nm:
        raise ArgumentError("static_brake_torque_nm", f"must exceed brake_max_nm ({plan.brake_max_nm:g} N m): "
                            f"static friction above kinetic, got {plan.static_brake_torque_nm:g}")


def run_test(tire: Tire, rig: Rig, plan: RigTestPlan = RigTestPlan()) -> RigTestTruth:
    """Simulate one whole test; the truth sampled at ``plan.sample_rate_hz``."""
    _check(plan)
    dt = 1.0 / plan.sample_rate_hz
    t_switch = plan.spin_up_s + plan.settle_s
    t_max = t_switch + 60.0
    grid = np.arange(0.0, t_max + plan.tail_s, dt)
    fz = rig.normal_load_n
    drive = Drive(np.array([0.0, plan.spin_up_s, t_switch]), np.array([0.0, plan.v0_mps, plan.v0_mps]), np.full(3, fz))
    p, tab = pack(tire, rig, model=5, drum="driven", drive=drive)
    p[k.SUSP], p[k.TB_T0], p[k.TB_RATE], p[k.TB_MAX], p[k.W_EPS], p[k.TB_SHAPE] = (
        k.SUSP_FREE, np.inf, plan.brake_rate_nm_per_s, plan.brake_max_nm, plan.brake_eps_radps,
        BRAKE_SHAPES[plan.brake_shape])
    ts, ys, phases, tbs = [], [], [], []

    def keep(t, y, phase_of_t, tb):
        ts.append(t), ys.append(y), phases.append(phase_of_t), tbs.append(tb)

    # spin-up and settle under speed control
    t, y, last, _, _ = _run(p, tab, np.zeros(k.NY), 0.0, t_switch - 1e-12, grid, plan)
    keep(t, y, np.where(t < plan.spin_up_s, PHASES["spin_up"], PHASES["settle"]), np.zeros(t.size))
    # road-load: the drum decelerates by the tire's friction alone; the brake ramps in
    p[k.DRUM] = k.DRUM_COUPLED
    tab = tab[:3] + (np.zeros(0),) * 3
    t_brake = t_switch + plan.brake_delay_s if plan.brake else None
    if not plan.brake:
        t, y, last, _, _ = _run(p, tab, last, t_switch, t_switch + plan.coast_s, grid, plan)
        keep(t, y, np.full(t.size, PHASES["road_load"]), np.zeros(t.size))
        return _truth(ts, ys, phases, tbs, fz, t_switch, None, None, None, None, True)
    model = LOCK_MODELS[plan.lock_model]
    ap = model.approach(p, tab, last, t_switch, t_brake, t_max, grid, plan, rig)
    for seg in ap.segments:
        keep(*seg)
    # lock: the brake holds the hub, the compliant suspension carries it (see module doc)
    y_lock = _release(ap.last)
    v_lock = float(y_lock[k.V])
    # a rigid rig holds the hub fixed (3-state model), a compliant one carries it on K_ST, C_ST (5-state)
    p[k.SUSP] = k.SUSP_RIGID if rig.suspension == "rigid" else k.SUSP_COMPLIANT
    segments, last, t_rest, status, held, slips = model.hold(p, tab, y_lock, ap, t_max, grid, plan, rig)
    for seg in segments:
        keep(*seg)
    if status != 1:
        raise SimulationError("the drum did not come to rest within 60 s")
    # tail at rest: drum held at 0, brake still on
    p[k.DRUM] = k.DRUM_FROZEN
    last[k.V] = 0.0
    t, y, _, _, _ = _run(p, tab, last, t_rest, t_rest + plan.tail_s, grid[grid > t_rest], plan)
    keep(t, y, np.full(t.size, PHASES["at_rest"]), np.full(t.size, plan.brake_max_nm))
    return _truth(ts, ys, phases, tbs, fz, t_switch, t_brake, ap.t_lock_s, v_lock, t_rest, held, slips)


def _truth(ts, ys, phases, tbs, fz, t_switch, t_brake, t_lock, v_lock, t_rest, held, slips=()) -> RigTestTruth:
    return RigTestTruth(np.concatenate(ts), np.concatenate(ys), np.concatenate(phases).astype(np.int8),
                        np.concatenate(tbs), fz, t_switch, t_brake, t_lock, v_lock, t_rest, held, tuple(slips))
