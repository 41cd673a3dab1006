"""Issue 2 speed target: a 3 s braking event (5-state + drum) at rtol 1e-6, at least 50x
faster than scipy's Radau with a plain-Python right-hand side, agreeing to 1 % of the peak
ring speed. Run: .venv/bin/python bench/bench_simulate.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).parent))
from common import best_of, report  # noqa: E402

from rigreplay.models import kernel as k  # noqa: E402
from rigreplay.models import load_rig, load_tire, pack  # noqa: E402
from rigreplay.models.simulate import DEFAULT_ATOL, locked_initial_state, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    tire = load_tire(ROOT / "sample_logs/tires/tire2.toml")
    rig = load_rig(ROOT / "sample_logs/rig.toml")
    y0 = locked_initial_state(tire, rig, v0_mps=10.0, ring_speed_radps=0.5)
    t_eval = np.linspace(0, 3.0, 3001)
    simulate(tire, rig, y0=y0, t_end_s=3.0, t_eval_s=t_eval)  # compile outside the timing
    ours_s, ours = best_of(lambda: simulate(tire, rig, y0=y0, t_end_s=3.0, t_eval_s=t_eval), repeat=5)

    # baseline: the kernel's own Python source (numba's py_func), run by the interpreter
    p, tab = pack(tire, rig, drum="coupled")
    rhs_py = k.rhs.py_func

    def fun(t, y):
        out = np.empty(6)
        rhs_py(t, y, p, tab, out)
        return out

    def drum_rest(t, y):
        return y[k.V]

    drum_rest.terminal = True
    t_stop = ours.t_rest_s or 3.0
    base_s, base = best_of(lambda: solve_ivp(fun, (0, 3.0), y0, method="Radau", rtol=1e-6, atol=DEFAULT_ATOL,
                                             t_eval=t_eval[t_eval <= t_stop], events=drum_rest), repeat=1)
    n = base.t.size
    w_ours, w_base = ours.ring_speed_radps[:n], base.y[k.W_R]
    peak = np.max(np.abs(w_base))
    dev = np.max(np.abs(w_ours - w_base)) / peak
    print(f"3 s braking event, tire 2, 5-state + drum: drum rest at {t_stop:.3f} s, "
          f"{ours.n_steps} steps; Radau {base.nfev} rhs calls")
    print(f"max |ring speed difference| = {dev * 100:.3f} % of the peak ({peak:.3f} rad/s)")
    report("simulate vs solve_ivp(Radau, plain Python rhs)", ours_s, base_s, 50)


if __name__ == "__main__":
    main()
