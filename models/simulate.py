"""Simulation of a braking event (ring, hub, bristle, drum) and the frozen-speed mode."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernel as k
from .errors import ArgumentError
from .params import Rig, Tire
from .rosenbrock import STATUS_MESSAGES, integrate
from .system import Drive, pack

# Absolute tolerances per state (theta_r, omega_r, z, theta_w, omega_w, v): the states differ
# by orders of magnitude (z ~ 1e-3 m, theta ~ 1e-2 rad, v ~ 10 m/s), so one scalar would
# either ignore z or over-resolve v. Each is ~1e-6 of the state's typical size.
DEFAULT_ATOL = np.array([1e-8, 1e-6, 1e-9, 1e-8, 1e-6, 1e-6])


@dataclass(frozen=True)
class SimulationResult:
    """Like scipy's OdeResult: failure is reported here, not raised."""

    t_s: np.ndarray
    y: np.ndarray  # (len(t_s), 6): theta_r, omega_r, z, theta_w, omega_w, v
    status: int
    message: str
    t_rest_s: float | None  # when the drum came to rest, if it did
    n_steps: int
    n_rhs: int

    @property
    def success(self) -> bool:
        """Whether the integration ended without failure (``status >= 0``)."""
        return self.status >= 0

    @property
    def ring_speed_radps(self) -> np.ndarray:
        """The ring's speed on ``t_s`` (rad/s)."""
        return self.y[:, k.W_R]

    @property
    def hub_speed_radps(self) -> np.ndarray:
        """The hub's (wheel's) speed on ``t_s`` (rad/s)."""
        return self.y[:, k.W_W]

    @property
    def dyno_speed_mps(self) -> np.ndarray:
        """The drum's surface speed on ``t_s`` (m/s)."""
        return self.y[:, k.V]


def locked_initial_state(tire: Tire, rig: Rig, *, v0_mps: float, model: int | None = None,
                         normal_load_n: float | None = None, ring_speed_radps: float = 0.0) -> np.ndarray:
    """The locked-wheel equilibrium at v0, with an optional ring-speed kick to start an oscillation."""
    p, tab = pack(tire, rig, model=model, normal_load_n=normal_load_n)
    y = np.zeros(k.NY)
    k.equilibrium(float(v0_mps), p, tab, y)
    y[k.W_R] += ring_speed_radps
    return y


def simulate(
    tire: Tire,
    rig: Rig,
    *,
    y0: np.ndarray,
    t_end_s: float,
    t_eval_s: np.ndarray | None = None,
    model: int | None = None,
    drum: str = "coupled",
    normal_load_n: float | None = None,
    drive: Drive | None = None,
    rtol: float = 1e-6,
    atol: np.ndarray | None = None,
    first_step_s: float = 1e-5,
    max_steps: int = 5_000_000,
    hold_at_rest: bool = False,
) -> SimulationResult:
    """Integrate a braking event from ``y0`` (6 states) over [0, t_end_s].

    ``drum``: "coupled" (road-load drum equation; the run ends cleanly when the drum comes
    to rest, or, with ``hold_at_rest``, continues with the drum held at 0), "frozen"
    (constant v = y0[5]) or "driven" (v and F_z from ``drive``).
    """
    if not (t_end_s > 0 and np.isfinite(t_end_s)):
        raise ArgumentError("t_end_s", f"must be positive and finite, got {t_end_s}")
    if rtol <= 0:
        raise ArgumentError("rtol", f"must be > 0, got {rtol}")
    y0 = np.asarray(y0, float)
    if y0.shape != (k.NY,):
        raise ArgumentError("y0", f"must have {k.NY} states, got shape {y0.shape}")
    p, tab = pack(tire, rig, model=model, drum=drum, normal_load_n=normal_load_n, drive=drive)
    if p[k.SUSP] == k.SUSP_RIGID:
        y0 = y0.copy()
        y0[k.TH_W] = y0[k.W_W] = 0.0
    t_eval = np.linspace(0.0, t_end_s, 2001) if t_eval_s is None else np.asarray(t_eval_s, float)
    if t_eval.size and (np.any(np.diff(t_eval) < 0) or t_eval[0] < 0 or t_eval[-1] > t_end_s):
        raise ArgumentError("t_eval_s", "must be sorted and inside [0, t_end_s]")
    atol = DEFAULT_ATOL if atol is None else np.broadcast_to(np.asarray(atol, float), (k.NY,)).copy()
    out = np.full((t_eval.size, k.NY), np.nan)
    y_last = np.zeros(k.NY)
    rest = k.V if p[k.DRUM] == k.DRUM_COUPLED else -1
    status, t_reached, n_steps, _, n_rhs = integrate(
        0.0, float(t_end_s), y0, p, tab, t_eval, float(rtol), atol,
        float(first_step_s), int(max_steps), rest, 0.0, tab[3].size > 0, out, y_last,
    )
    t_rest = None
    if status == 1:
        t_rest = float(t_reached)
        if hold_at_rest and t_reached < t_end_s:
            # the drum is held at rest: continue with its speed frozen at 0
            p[k.DRUM] = k.DRUM_FROZEN
            later = t_eval > t_reached
            sub = np.full((int(later.sum()), k.NY), np.nan)
            y_rest = y_last.copy()
            status, _, n2, _, r2 = integrate(
                float(t_reached), float(t_end_s), y_rest, p, tab, t_eval[later],
                float(rtol), atol, float(first_step_s), int(max_steps), -1, 0.0, tab[3].size > 0, sub, y_last,
            )
            out[later] = sub
            n_steps += n2
            n_rhs += r2
            if status == 0:
                status = 1
    return SimulationResult(t_eval, out, int(status), STATUS_MESSAGES[int(status)], t_rest, int(n_steps), int(n_rhs))
