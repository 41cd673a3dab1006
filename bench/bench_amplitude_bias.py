"""Where the −0.025 m/s bias of v* measured comes from (issue #41, item 2), on the independent
generator (bench/indep_sim.py: its own LuGre model, solve_ivp, nothing of the project's):

1. At a frozen drum speed, the nonlinear model's oscillation grows at a rate that depends on its
   amplitude A: the kappa R |omega_r| z term of the bristle equation is not smooth at the locked
   ring's omega_r = 0, and its first harmonic acts in proportion to A (growth_fit.py's
   describing-function term). The table: sigma measured from the simulated peaks at v* (the
   linear, zero-amplitude crossing), above and below it, for amplitudes from 1e-4 to 1 rad/s;
   then d sigma / d A and d sigma / d v at v*, and the v* shift  -(d sigma/dA) A / (d sigma/dv).
2. A whole test (the drum decelerating under the tire's friction) with a near-noise-free ring:
   v* measured by `rigreplay analyze` against the frozen truth, for drum masses M (a heavier drum
   decelerates slower: the mode decays longer before v* and arrives there smaller).
The frozen linear v* (the model's definition, docs/model.md) is the A -> 0 limit; a test sees
v* at the amplitude the oscillation has when it turns.

Usage: python bench/bench_amplitude_bias.py [--kt 15000] [--masses 400,800]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import indep_sim as S  # noqa: E402


def frozen_sigma(p, v: float, amplitude: float, t_end: float = 3.0) -> tuple[float, float]:
    """(sigma [1/s], the mean peak amplitude [rad/s]) of the frozen nonlinear model started
    ``amplitude`` off its equilibrium: a line through the log of the ring speed's peaks after 0.3 s."""
    from scipy.signal import find_peaks

    t, w = S.simulate_frozen(p, v, t_end, perturb=amplitude)
    w = w - np.mean(w[len(w) // 2:])
    pk, _ = find_peaks(np.abs(w), distance=200)
    sel = t[pk] > 0.3
    return float(np.polyfit(t[pk][sel], np.log(np.abs(w[pk][sel])), 1)[0]), float(np.abs(w[pk][sel]).mean())


def amplitude_table(case) -> None:
    v_star = S.crossings(case.p)[1]
    print(f"{case.name}: frozen linear v* {v_star:.4f} m/s")
    print("| v [m/s] | A = 1e-4 | 0.05 | 0.3 | 1.0 rad/s |")
    print("|---|---|---|---|---|")
    rows = {}
    for v in (v_star - 0.03, v_star, v_star + 0.03):
        rows[v] = [frozen_sigma(case.p, v, a) for a in (1e-4, 0.05, 0.3, 1.0)]
        print(f"| {v:.3f} | " + " | ".join(f"{s:+.4f} (A {a:.2g})" for s, a in rows[v]) + " |")
    (s0, a0), *_, (s1, a1) = rows[v_star]
    dsig_da = (s1 - s0) / (a1 - a0)
    dsig_dv = (rows[v_star + 0.03][0][0] - rows[v_star - 0.03][0][0]) / 0.06
    print(f"d sigma/d A at v*: {dsig_da:+.4f} 1/s per rad/s; d sigma/d v: {dsig_dv:+.3f} 1/s per m/s; "
          f"v* shift at A = 0.5 / 1 rad/s: {-dsig_da * 0.5 / dsig_dv:+.4f} / {-dsig_da / dsig_dv:+.4f} m/s")


def whole_tests(kt: float, masses) -> None:
    print("| M [kg] | drum decel [m/s^2] | ring amplitude at v* [rad/s] | v* frozen | v* measured | bias [m/s] |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        S.write_shared(out)
        for m in masses:
            case = S._c(f"b_kt{int(kt)}_m{int(m)}", kt, 1.5, (1.0, 0.6), 9400, 2100, m, 10, "exp", 0.050, 7,
                        S.Sensors(ring_noise=0.0005, hub_noise=0.0005))
            S.write_case(case, out)
            truth = json.loads((out / f"{case.name}.truth.json").read_text())
            r = subprocess.run([sys.executable, "-m", "rigreplay.replay.cli", "analyze", str(out / f"{case.name}.blf"),
                                "--tire", str(out / f"{case.name}.tire.toml"), "--rig", str(out / f"{case.name}.rig.toml"),
                                "--dbc", str(out / "daq_rig.dbc"), "--channels", str(out / "channels.toml"), "--json"],
                               capture_output=True, text=True)
            e = json.loads(r.stdout)["events"][0]
            got = e["v_star_measured_mps"]
            tr = S.simulate(case)
            sel = (tr.t > tr.t_lock + 0.1) & (tr.t < tr.t_stop - 0.05)
            decel = -np.polyfit(tr.t[sel], tr.v[sel], 1)[0]
            near = sel & (np.abs(tr.v - truth["v_star_mps"]) < 0.05 * decel)  # +-50 ms about v*
            amp = float(np.abs(tr.wr[near] - np.mean(tr.wr[near])).max()) if near.any() else float("nan")
            bias = "" if got is None else f"{got - truth['v_star_mps']:+.4f}"
            print(f"| {m:g} | {decel:.2f} | {amp:.3f} | {truth['v_star_mps']:.4f} | {got if got is None else f'{got:.4f}'} "
                  f"({e['v_star_measured_status']}) | {bias} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kt", type=float, default=15000.0)
    ap.add_argument("--masses", default="400,800")
    args = ap.parse_args()
    amplitude_table(S._c(f"frozen_kt{int(args.kt)}", args.kt, 1.5, (1.0, 0.6), 9400, 2100, 400, 10, "exp", 0.05, 7))
    whole_tests(args.kt, [float(x) for x in args.masses.split(",")])


if __name__ == "__main__":
    main()
