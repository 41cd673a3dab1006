"""``rigreplay fit``: friction and damping parameters from rig logs."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "identify mu_s, mu_c and C_T from braking tests and write a fitted tire file"
DESCRIPTION = """\
Identify the tire's friction and damping from one or more braking tests (the paper's
section 4):
  friction  mu_s, mu_c: least squares between the measured drum speed and the one integrated
            from M dv/dt = -g(v) F_z from the same initial speed (v_s, alpha held fixed),
            per test, averaged over the tests (the spread is reported);
  damping   C_T: damped sinusoids (magnitude, phase, decay, frequency) fitted to the sidewall
            twist just after lock (above v*, where it decays); C_T is the value whose model
            decay rates match, with the stiffness as given.
Writes FITTED.toml (the tire file with the fitted values; uncertainties and residuals in its
header) and FITTED.fit.json; --rrd shows the fits over the data.

examples:
  rigreplay fit sample_logs/tire2_v10.blf sample_logs/tire2_two_events.blf \\
      --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml -o out/tire2_fitted.toml
  rigreplay fit run1.mcap run2.mcap --tire t.toml --rig r.toml -o t_fit.toml --rrd out/fit.rrd --json
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG")
    p.add_argument("--tire", required=True, type=Path, metavar="TIRE.toml",
                   help="starting tire file: stiffness, inertia, bristle and Stribeck shape are taken from it")
    p.add_argument("--rig", required=True, type=Path, metavar="RIG.toml")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="FITTED.toml")
    p.add_argument("--dbc", type=Path)
    p.add_argument("--channels", type=Path)
    p.add_argument("--rrd", type=Path, metavar="OUT.rrd", help="also write the fits over the data to an .rrd")
    p.add_argument("--json", action="store_true", help="print the fit as JSON")


def run(args: argparse.Namespace) -> int:
    from ...models import load_rig, load_tire
    from ..atomic import atomic_path
    from ..fit import fit_curves, fit_json, fit_logs, fitted_tire_toml

    if args.output.suffix.lower() != ".toml":
        from ..errors import OutputError

        raise OutputError(str(args.output), "the fitted tire is a tire file: name it .toml")
    tire, rig = load_tire(args.tire), load_rig(args.rig)
    res = fit_logs(args.logs, tire, rig, dbc=args.dbc, channels=args.channels)
    with atomic_path(args.output) as tmp:
        tmp.write_text(fitted_tire_toml(args.tire, res, args.logs))
    load_tire(args.output)  # the file we wrote must load like any tire file
    info = fit_json(res, args.logs, args.tire)
    companion = args.output.with_suffix(".fit.json")
    with atomic_path(companion) as tmp:
        tmp.write_text(json.dumps(info, indent=2))
    if args.rrd:
        from dataclasses import replace

        from ..rerun_out.fit_view import write_fit_rrd

        write_fit_rrd(fit_curves(res, replace(tire, mu_s=res.friction.mu_s, mu_c=res.friction.mu_c), rig), args.rrd)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        f = res.friction
        print(f"mu_s = {f.mu_s:.4f} +- {f.mu_s_sd:.4f}, mu_c = {f.mu_c:.4f} +- {f.mu_c_sd:.4f} "
              f"({f.n_tests} test(s); drum residual {f.residual_rms_mps:.4f} m/s rms)")
        print(f"C_T = {res.ct_nms_per_rad:.3f} +- {res.ct_se_nms_per_rad:.3f} Nm s/rad "
              f"({len(res.damping)} event(s), spread {res.ct_spread_nms_per_rad:.3f})")
        for s in res.skipped:
            print(f"  skipped: {s}")
        print(f"wrote {args.output} and {companion}" + (f" and {args.rrd}" if args.rrd else ""))
    return 0
