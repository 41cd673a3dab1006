"""``rigreplay bifurcation``: the model's de-stabilizing speed(s), for one parameter set or a sweep."""
from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path
from typing import TYPE_CHECKING

from . import _types as T

if TYPE_CHECKING:
    import numpy as np

HELP = "print the model's de-stabilizing speed v* (all sigma = 0 crossings), or sweep parameters"
DESCRIPTION = """\
Print the model's de-stabilizing speed v* for a tire on a rig: every drum speed where the
growth rate sigma(v) of the torsional mode crosses zero, the highest destabilizing one
being v*. With --sweep, v* over a grid of one or more parameters (e.g. the paper's
Figure 4: --sweep kt_nm_per_rad=4000:50000:20; Figure 5: add kst_nm_per_rad=2000:60000:20).

examples:
  rigreplay bifurcation --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml
  rigreplay bifurcation --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml \\
      --model 3 --sweep kt_nm_per_rad=4000:50000:10 --json
"""


def parse_sweep(text: str) -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:N`` -> (name, N values from LO to HI, evenly spaced); an ``ArgumentTypeError`` else."""
    import numpy as np

    try:
        name, rng = text.split("=", 1)
        lo, hi, n = rng.split(":")
        lo_f, hi_f, n_i = float(lo), float(hi), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=LO:HI:N (e.g. kt_nm_per_rad=4000:50000:20), got {text!r}") from None
    if n_i < 1 or not (math.isfinite(lo_f) and math.isfinite(hi_f)):
        raise argparse.ArgumentTypeError(f"N must be >= 1 and LO, HI finite in {text!r}")
    return name.strip(), np.linspace(lo_f, hi_f, n_i)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``bifurcation``: the tire and rig files, the model, load and speed range, ``--sweep``, and the
    outputs (``--json``, ``--png``, ``--rrd``)."""
    p.add_argument("--tire", required=True, metavar="TIRE.toml", help="tire parameter file")
    p.add_argument("--rig", required=True, metavar="RIG.toml", help="rig parameter file")
    p.add_argument("--model", type=int, choices=(3, 5), default=None,
                   help="3-state (rigid suspension) or 5-state (compliant); default: from the rig's suspension")
    p.add_argument("--load-n", type=T.positive, default=None, metavar="FZ_N",
                   help="normal load F_z [N] (default: the rig's nominal load)")
    p.add_argument("--v-min-mps", type=T.positive, default=None, help="lowest drum speed searched [m/s] (default 0.1)")
    p.add_argument("--v-max-mps", type=T.positive, default=None, help="highest drum speed searched [m/s] (default 30)")
    p.add_argument("--sweep", action="append", type=parse_sweep, default=[], metavar="NAME=LO:HI:N",
                   help="sweep a parameter (repeat for a plane); NAME is a tire/rig key such as kt_nm_per_rad")
    p.add_argument("--json", action="store_true", help="machine-readable output (keys v_star_mps, crossings_mps)")
    p.add_argument("--png", type=Path, metavar="OUT.png",
                   help="draw it: sigma(v) with the crossings; v* against a swept axis; the v* plane of two")
    p.add_argument("--rrd", type=Path, metavar="OUT.rrd", help="the same picture (and the v* grid) as a Rerun recording")


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def run(args: argparse.Namespace) -> int:
    """``bifurcation``: prints the model's v* and crossings (m/s), or v* over a sweep; exit status 0."""
    from ...models import load_rig, load_tire
    from ...models.system import model_states

    tire, rig = load_tire(args.tire), load_rig(args.rig)
    model = model_states(rig, args.model)
    grid = {k: v for k, v in (("v_min_mps", args.v_min_mps), ("v_max_mps", args.v_max_mps)) if v is not None}
    head = {"tire": tire.name, "rig": rig.name, "model_states": model,
            "normal_load_n": float(args.load_n if args.load_n is not None else rig.normal_load_n)}
    (_swept if args.sweep else _one_load)(args, tire, rig, model, grid, head)
    return 0


def _one_load(args, tire, rig, model: int, grid: dict, head: dict) -> None:
    """v* and the crossings at one load: JSON (``ModelVStar``) or text, and the picture."""
    import numpy as np
    from ...models import crossings
    from ...models.uncertainty import v_star_sd_from_parameters

    from ..model_output import ModelVStar
    from ..serialise import dumps

    c = crossings(tire, rig, model=model, normal_load_n=args.load_n, **grid)
    # a fitted tire file carries its parameters' covariance: v*'s sd from it (delta method)
    sd = v_star_sd_from_parameters(tire, rig, c.v_star_mps, model=model, normal_load_n=args.load_n)
    ci = None if sd is None or not math.isfinite(sd) else (c.v_star_mps - 1.96 * sd, c.v_star_mps + 1.96 * sd)
    out = ModelVStar(**head, v_star_mps=c.v_star_mps, v_star_sd_from_parameters_mps=_num(sd),
                     v_star_ci95_from_parameters_mps=ci, crossings_mps=tuple(c.crossings_mps),
                     destabilizing=tuple(bool(d) for d in c.destabilizing),
                     frequency_at_v_star_hz=_num(c.frequency_at_v_star_hz),
                     v_range_mps=(c.v_min_mps, c.v_max_mps), unstable_at_v_max=bool(c.unstable_at_v_max))
    if args.json:
        print(dumps(out))
    else:
        vs = "none" if c.v_star_mps is None else f"{c.v_star_mps:.3f} m/s ({c.frequency_at_v_star_hz:.1f} Hz)"
        if ci is not None:
            vs += f", 95 % from the fitted parameters {ci[0]:.3f} to {ci[1]:.3f} m/s"
        if c.unstable_at_v_max:
            vs += f"; sigma > 0 at {c.v_max_mps:g} m/s: unstable above the range searched (raise --v-max-mps)"
        print(f"{tire.name} on {rig.name} ({model}-state, F_z {head['normal_load_n']:.0f} N): v* = {vs}")
        listed = ", ".join(f"{v:.3f}{' (destabilizing)' if d else ' (restabilizing)'}"
                           for v, d in zip(c.crossings_mps, c.destabilizing, strict=True)) or "none"
        print(f"sigma = 0 crossings in [{c.v_min_mps:g}, {c.v_max_mps:g}] m/s: {listed}")
    if args.png or args.rrd:
        from ...models import growth_rate
        from ..report.figures import growth_figure

        v = np.linspace(c.v_min_mps, c.v_max_mps, 400)
        sig = growth_rate(tire, rig, v, model=model, normal_load_n=args.load_n).sigma_per_s
        _draw(args, lambda: growth_figure(v, sig, list(zip(c.crossings_mps, c.destabilizing, strict=True)),
                                          title=f"{tire.name} on {rig.name}: growth rate against drum speed"))


def _swept(args, tire, rig, model: int, grid: dict, head: dict) -> None:
    """v* over the swept parameters: JSON (``ModelSweep``) or a table, and the picture."""
    import numpy as np
    from ...models import sweep
    from ...models.errors import ArgumentError

    from ..model_output import ModelSweep, Sweep
    from ..serialise import dumps

    names = [n for n, _ in args.sweep]
    if len(set(names)) < len(names):
        raise ArgumentError("--sweep", f"each parameter can be swept once, got {', '.join(names)}")
    axes = dict(args.sweep)
    if (args.png or args.rrd) and len(axes) > 2:
        raise ArgumentError("--png/--rrd", "a picture shows one or two swept axes, not more")
    s = sweep(tire, rig, axes, model=model, normal_load_n=args.load_n, **grid)
    if args.png or args.rrd:
        from ..report.figures import sweep_figure

        _draw(args, lambda: sweep_figure(s, title=f"{tire.name} on {rig.name}: v* over {' x '.join(s.names)}"),
              s=s, title=f"{tire.name} on {rig.name}: v* over {' x '.join(s.names)}")
    if args.json:
        vstar = np.vectorize(_num, otypes=[object])(s.v_star_mps).tolist()
        cr = tuple(tuple(float(x) for x in row if math.isfinite(x))
                   for row in s.crossings_mps.reshape(-1, s.crossings_mps.shape[-1]))
        sweep_out = Sweep(tuple(s.names), tuple(tuple(float(x) for x in v) for v in s.values), vstar, cr)
        print(dumps(ModelSweep(**head, sweep=sweep_out)))
        return
    print(f"{tire.name} on {rig.name} ({model}-state): v* [m/s] over {' x '.join(s.names)} (- = no crossing)")
    if len(s.names) == 1:
        for x, v in zip(s.values[0], s.v_star_mps, strict=True):
            print(f"  {s.names[0]} = {x:12.6g}   v* = {'-' if not np.isfinite(v) else f'{v:.3f}'}")
        return
    flat = s.v_star_mps.reshape(s.values[0].size, -1)
    print(f"  rows: {s.names[0]}; columns: {' x '.join(s.names[1:])}")
    cols = [", ".join(f"{x:g}" for x in combo) for combo in itertools.product(*s.values[1:])]
    width = max(7, *(len(c) + 1 for c in cols))
    print(f"  {'':>10s} " + "".join(f"{c:>{width}s}" for c in cols))
    for x, row in zip(s.values[0], flat, strict=True):
        print(f"  {x:10.5g} " + "".join(f"{'-':>{width}s}" if not np.isfinite(v) else f"{v:{width}.2f}" for v in row))


def _draw(args, make_figure, *, s=None, title: str = "") -> None:
    """--png and --rrd of the picture ``make_figure`` draws (the sweep's grid into the .rrd too)."""
    from ..atomic import atomic_path
    from ..report.figures import png_bytes

    png = png_bytes(make_figure())
    if args.png:
        with atomic_path(args.png) as tmp:
            tmp.write_bytes(png)
        print(f"wrote {args.png}")
    if args.rrd:
        from ..rerun_out.sweep_view import write_sweep_rrd

        write_sweep_rrd(args.rrd, png=png, title=title or "growth rate against drum speed",
                        names=s.names if s is not None else (), values=s.values if s is not None else (),
                        v_star_mps=s.v_star_mps if s is not None else None)
        print(f"wrote {args.rrd}")
