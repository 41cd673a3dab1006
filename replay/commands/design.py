"""``rigreplay design``: the value of one parameter that puts v* at a target speed."""
from __future__ import annotations

import argparse

from . import _types as T

HELP = "find the value of a tire or rig parameter that puts the de-stabilizing speed v* at a target"
DESCRIPTION = """\
The design inverse: scan v* over a range of one parameter (kt_nm_per_rad, kst_nm_per_rad,
ct_nms_per_rad, mu_s, ...; every parameter `bifurcation --sweep` takes), and report every
value that puts v* at the target speed — several when v* is not monotonic in it — or that
none in the range does (with the span of v* met there). Default range: a tenth to ten times
the value in the files.

examples:
  rigreplay design --tire sample_logs/tires/tire1.toml --rig sample_logs/rig.toml \\
      --target-v-star-mps 2 --vary kt_nm_per_rad
  rigreplay design --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml \\
      --target-v-star-mps 3 --vary kst_nm_per_rad --range 2000:60000 --json
"""


def _range(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI, got {text!r}") from None
    return lo, hi


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``design``: the tire and rig files, the target v* (m/s), the parameter to vary and its range,
    the model, the load and ``--json``."""
    p.add_argument("--tire", required=True, metavar="TIRE.toml")
    p.add_argument("--rig", required=True, metavar="RIG.toml")
    p.add_argument("--target-v-star-mps", required=True, type=T.positive, metavar="V", help="the v* wanted [m/s]")
    p.add_argument("--vary", required=True, metavar="NAME", help="the parameter to vary (e.g. kt_nm_per_rad)")
    p.add_argument("--range", type=_range, default=None, metavar="LO:HI", help="the values searched")
    p.add_argument("--model", type=int, choices=(3, 5), default=None, help="3- or 5-state (default: the rig's)")
    p.add_argument("--load-n", type=T.positive, default=None, metavar="FZ_N", help="normal load (default: the rig's)")
    p.add_argument("--json", action="store_true", help="machine-readable output (keys values, v_star_span_mps)")


def run(args: argparse.Namespace) -> int:
    """``design``: prints every value of the parameter that puts v* at the target (or v*'s span when
    none does); exit status 0."""
    from ...models import load_rig, load_tire
    from ...models.design import solve

    tire, rig = load_tire(args.tire), load_rig(args.rig)
    lo, hi = args.range if args.range else (None, None)
    d = solve(tire, rig, args.vary, args.target_v_star_mps, lo=lo, hi=hi, model=args.model,
              normal_load_n=args.load_n)
    if args.json:
        from ..model_output import DesignOutput
        from ..serialise import dumps

        print(dumps(DesignOutput(d.name, d.target_v_star_mps, tuple(d.values), tuple(d.range_),
                                 tuple(d.v_star_span_mps) if d.v_star_span_mps else None)))
        return 0
    if d.values:
        print(f"v* = {d.target_v_star_mps:g} m/s at {d.name} = " + ", ".join(f"{x:.6g}" for x in d.values))
    else:
        span = (f"v* spans {d.v_star_span_mps[0]:.3f}-{d.v_star_span_mps[1]:.3f} m/s there"
                if d.v_star_span_mps else "no v* at all there")
        print(f"no {d.name} in [{d.range_[0]:g}, {d.range_[1]:g}] puts v* at {d.target_v_star_mps:g} m/s ({span})")
    return 0
