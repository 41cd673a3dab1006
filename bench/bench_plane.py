"""Issue 2 speed target: the Figure 5 plane (K_T x K_ST, 100 x 100) in under 2 s on 2 cores,
and the ratio against a per-point loop of numpy.linalg.eigvals + bisection.
Run: .venv/bin/python bench/bench_plane.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import best_of, report  # noqa: E402

from rigreplay.models import load_rig, load_tire, sweep, with_value  # noqa: E402
from rigreplay.models.stability import growth_rate_packed  # noqa: E402
from rigreplay.models.system import pack  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KT = np.linspace(4000, 60000, 100)
KST = np.geomspace(2000, 1e6, 100)


def per_point_v_star(tire, rig, kt, kst, v_grid, n_bisect=32):
    """The baseline: for one point, numpy eigvals on the speed grid, then bisection on sigma."""
    t, r = with_value(tire, rig, "kt_nm_per_rad", kt)
    t, r = with_value(t, r, "kst_nm_per_rad", kst)
    p, tab = pack(t, r)
    sig = growth_rate_packed(v_grid, p, tab).sigma_per_s
    for i in range(v_grid.size - 1, 0, -1):
        if sig[i - 1] > 0 >= sig[i]:
            lo, hi = v_grid[i - 1], v_grid[i]
            for _ in range(n_bisect):
                mid = 0.5 * (lo + hi)
                if growth_rate_packed(mid, p, tab).sigma_per_s[0] > 0:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
    return np.nan


def main() -> None:
    tire = load_tire(ROOT / "sample_logs/tires/tire2.toml")
    rig = load_rig(ROOT / "sample_logs/rig.toml")
    axes = {"kt_nm_per_rad": KT, "kst_nm_per_rad": KST}
    sweep(tire, rig, {"kt_nm_per_rad": KT[:2], "kst_nm_per_rad": KST[:2]})  # compile outside the timing
    ours_s, s = best_of(lambda: sweep(tire, rig, axes), repeat=3)
    print(f"Figure 5 plane, 100 x 100: {ours_s:.3f} s ({'meets' if ours_s < 2 else 'MISSES'} the 2 s target)")
    # the baseline on a sample of 100 points (a full plane would take minutes), scaled per point
    rng = np.random.default_rng(0)
    idx = [(rng.integers(100), rng.integers(100)) for _ in range(100)]
    v_grid = np.linspace(0.1, 30.0, 150)
    base_s, vals = best_of(lambda: [per_point_v_star(tire, rig, KT[i], KST[j], v_grid) for i, j in idx], repeat=1)
    base_full_s = base_s / len(idx) * KT.size * KST.size
    dev = np.nanmax(np.abs(np.array(vals) - np.array([s.v_star_mps[i, j] for i, j in idx])))
    print(f"baseline per point {base_s / len(idx) * 1e3:.1f} ms -> {base_full_s:.1f} s for the plane "
          f"(max |v* difference| on the sampled points {dev:.2e} m/s)")
    report("Figure 5 plane vs per-point eigvals + bisection", ours_s, base_full_s, 1)


if __name__ == "__main__":
    main()
