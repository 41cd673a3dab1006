"""A whole locked-wheel braking test on the dyno, as the rig simulator runs it.

Phases: the drum spins the free-rolling tire up to v0 under speed control and settles;
the dyno switches to road-load (drum mass M); a brake-torque ramp on the hub slows it until
it locks; the locked wheel is held by the brake and carried by the suspension — compliant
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
* The brake holds as long as its torque exceeds the torque through the suspension; the
  result says whether that held (``brake_held``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .errors import SimulationError
from .params import Rig, Tire
from .rosenbrock import STATUS_MESSAGES, integrate
from .simulate import DEFAULT_ATOL
from .system import Drive, pack

BRAKE_SHAPES = {"ramp": k.TB_RAMP, "step": k.TB_STEP, "exponential": k.TB_EXPONENTIAL}
PHASES = {"spin_up": 0, "settle": 1, "road_load": 2, "braking": 3, "locked": 4, "at_rest": 5}


@dataclass(frozen=True)
class RigTestPlan:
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


@dataclass(frozen=True)
class RigTestTruth:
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


def run_test(tire: Tire, rig: Rig, plan: RigTestPlan = RigTestPlan()) -> RigTestTruth:
    """Simulate one whole test; the truth sampled at ``plan.sample_rate_hz``."""
    dt = 1.0 / plan.sample_rate_hz
    t_switch = plan.spin_up_s + plan.settle_s
    t_max = t_switch + 60.0
    grid = np.arange(0.0, t_max + plan.tail_s, dt)
    fz = rig.normal_load_n
    drive = Drive(np.array([0.0, plan.spin_up_s, t_switch]), np.array([0.0, plan.v0_mps, plan.v0_mps]), np.full(3, fz))
    p, tab = pack(tire, rig, model=5, drum="driven", drive=drive)
    if plan.brake_shape not in BRAKE_SHAPES:
        raise SimulationError(f"brake shape {plan.brake_shape!r}: use one of {', '.join(BRAKE_SHAPES)}")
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
    p[k.TB_T0] = t_brake
    t, y, last, t_lock, status = _run(p, tab, last, t_switch, t_max, grid, plan, k.W_W, plan.lock_speed_radps)
    tb = np.array([k.brake_torque(x, p) for x in t])
    keep(t, y, np.where(t < t_brake, PHASES["road_load"], PHASES["braking"]), tb)
    if status != 1:
        raise SimulationError("the wheel never locked (brake too weak for the transmitted torque?)")
    tb_lock = k.brake_torque(t_lock, p)
    # lock: the brake holds the hub, the compliant suspension carries it (see module doc)
    y_lock = last.copy()
    y_lock[k.TH_R] -= y_lock[k.TH_W]
    y_lock[k.TH_W] = 0.0
    y_lock[k.W_W] = 0.0
    v_lock = float(y_lock[k.V])
    # a rigid rig holds the hub fixed (3-state model), a compliant one carries it on K_ST, C_ST (5-state)
    p[k.SUSP] = k.SUSP_RIGID if rig.suspension == "rigid" else k.SUSP_COMPLIANT
    t, y, last, t_rest, status = _run(p, tab, y_lock, t_lock, t_max, grid[grid > t_lock], plan, k.V, 0.0)
    if p[k.SUSP] == k.SUSP_RIGID:
        y[:, k.TH_W] = y[:, k.W_W] = 0.0
        last[k.TH_W] = last[k.W_W] = 0.0
    tb_hold = np.array([k.brake_torque(x, p) for x in t])
    keep(t, y, np.full(t.size, PHASES["locked"]), tb_hold)
    through = np.abs(rig.kst_nm_per_rad * y[:, k.TH_W] + rig.cst_nms_per_rad * y[:, k.W_W])
    held = bool(np.all(through <= tb_hold)) and tb_lock > 0
    if status != 1:
        raise SimulationError("the drum did not come to rest within 60 s")
    # tail at rest: drum held at 0, brake still on
    p[k.DRUM] = k.DRUM_FROZEN
    last[k.V] = 0.0
    t, y, _, _, _ = _run(p, tab, last, t_rest, t_rest + plan.tail_s, grid[grid > t_rest], plan)
    keep(t, y, np.full(t.size, PHASES["at_rest"]), np.full(t.size, plan.brake_max_nm))
    return _truth(ts, ys, phases, tbs, fz, t_switch, t_brake, t_lock, v_lock, t_rest, held)


def _truth(ts, ys, phases, tbs, fz, t_switch, t_brake, t_lock, v_lock, t_rest, held) -> RigTestTruth:
    return RigTestTruth(np.concatenate(ts), np.concatenate(ys), np.concatenate(phases).astype(np.int8),
                     np.concatenate(tbs), fz, t_switch, t_brake, t_lock, v_lock, t_rest, held)
