"""``rigreplay fit``: friction and damping parameters from rig logs."""
from __future__ import annotations

import argparse
from pathlib import Path

from . import _types as T

HELP = "identify friction, damping and stiffness from braking tests and write a fitted tire file"
DESCRIPTION = """\
Identify what the mapped channels allow from one or more braking tests (the paper's section 4):
  friction  mu_s, mu_c (and vs, alpha with --free): least squares between the measured drum
            speed and the one integrated from M dv/dt = -g(v - R w_ring) F_z, per event (drum
            speed, load and ring speed; the rig file's drum mass);
  torsion   ct (C_T) and kt (a factor on the tire file's stiffness law; reported as the effective
            K_T at lock): the model fitted to the measured ring and hub speed (and the twist when
            mapped) over the first 0.4 s after lock, with the fitted friction.
Each parameter ends fitted (value +- sd; 95 % interval +- 1.96 sd, including the scatter between
events and a model-error floor), fixed (not in --free) or not identifiable (with the reason).
Writes FITTED.toml (the tire file with the fitted values and an [uncertainty] table that
analyze and bifurcation read for v*'s interval) and FITTED.fit.json; --rrd shows the fits over
the data.

examples:
  rigreplay fit sample_logs/tire2_v10.blf sample_logs/tire2_two_events.blf \\
      --tire sample_logs/tires/tire2.toml --rig sample_logs/rig.toml -o out/tire2_fitted.toml
  rigreplay fit run1.mcap run2.mcap --tire t.toml --rig r.toml -o t_fit.toml --free mu_s,mu_c,ct --json
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``fit``: the logs, the starting tire and the rig, the fitted tire file to write, the DBC and
    channel map, ``--free``, ``--rrd``, ``--json`` and ``--force``."""
    p.add_argument("logs", nargs="+", type=T.log_path, metavar="LOG", help="rig logs: paths or URLs fsspec reads")
    p.add_argument("--tire", required=True, type=Path, metavar="TIRE.toml",
                   help="starting tire file: stiffness, inertia, bristle and Stribeck shape are taken from it")
    p.add_argument("--rig", required=True, type=Path, metavar="RIG.toml")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="FITTED.toml")
    p.add_argument("--dbc", type=Path)
    p.add_argument("--channels", type=Path)
    p.add_argument("--free", default="mu_s,mu_c,ct,kt", metavar="NAMES",
                   help="comma-separated parameters to fit, of mu_s, mu_c, vs, alpha, ct, kt (default "
                        "mu_s,mu_c,ct,kt); the others keep the --tire file's values")
    p.add_argument("--rrd", type=Path, metavar="OUT.rrd", help="also write the fits over the data to an .rrd")
    p.add_argument("--json", action="store_true", help="print the fit as JSON")
    p.add_argument("--force", action="store_true",
                   help="write FITTED.toml even when it is one of the inputs (e.g. the --tire file itself)")


def _check_outputs(args: argparse.Namespace) -> None:
    """No output is one of the inputs (the same file after resolving links): FITTED.toml may be
    the --tire file only with --force; the .fit.json and the --rrd never are."""
    from ...decoders.formats import manifest_path
    from ..atomic import refuse_inputs

    inputs = [args.tire, args.rig, args.dbc, args.channels, *args.logs, *(manifest_path(x) for x in args.logs)]
    if not args.force:
        refuse_inputs(args.output, inputs, what="fitted tire file", hint=" (--force writes it all the same)")
    refuse_inputs(args.output.with_suffix(".fit.json"), inputs, what="fit's companion .fit.json")
    if args.rrd:
        refuse_inputs(args.rrd, [*inputs, args.output], what="--rrd output")


def run(args: argparse.Namespace) -> int:
    """``fit``: fits the ``--free`` parameters to the logs, writes the fitted tire file, its .fit.json
    (and the .rrd) and prints what was fitted; exit status 0, ``OutputError`` for an output not .toml."""
    from ...models import load_rig, load_tire
    from ..atomic import atomic_path
    from ..fit import PARAMETERS, fit_logs, parse_free
    from ..fit_document import fit_document
    from ..fit_output import fit_curves, fitted_tire_toml
    from ..serialise import dumps

    if args.output.suffix.lower() != ".toml":
        from ..errors import OutputError

        raise OutputError(str(args.output), "the fitted tire is a tire file: name it .toml")
    _check_outputs(args)
    free = parse_free(args.free)
    tire, rig = load_tire(args.tire), load_rig(args.rig)
    res = fit_logs(args.logs, tire, rig, dbc=args.dbc, channels=args.channels, free=free)
    with atomic_path(args.output) as tmp:
        tmp.write_text(fitted_tire_toml(args.tire, res, args.logs))
    load_tire(args.output)  # the file we wrote must load like any tire file
    from ..fit_checks import assumptions, v_star_shifts

    said = assumptions(res, rig)
    shifts = v_star_shifts(res, tire, rig)
    doc = fit_document(res, args.logs, args.tire, assumptions=said, shifts=shifts)
    companion = args.output.with_suffix(".fit.json")
    with atomic_path(companion) as tmp:
        tmp.write_text(dumps(doc))
    if args.rrd:
        from ..rerun_out.fit_view import write_fit_rrd

        write_fit_rrd(fit_curves(res, rig), args.rrd, result=res)
    if args.json:
        print(dumps(doc))
        return 0
    print(f"{len(res.events)} braking event(s) from {len(args.logs)} log(s)")
    for x in PARAMETERS:
        p = res.parameters[x]
        name = "kt (factor on the stiffness law)" if x == "kt" else x
        if p.state == "fitted":
            lo, hi = p.ci95
            print(f"  {name:34s} {p.value:10.5g} +- {p.sd:.2g}  [95 %: {lo:.5g} .. {hi:.5g}]  fitted")
        else:
            print(f"  {name:34s} {p.value:10.5g}  {p.state.replace('_', ' ')}" + (f": {p.reason}" if p.reason else ""))
    if res.kt_at_lock_nm_per_rad is not None and res.parameters["kt"].state == "fitted":
        print(f"  effective K_T at lock {res.kt_at_lock_nm_per_rad:.0f} +- {res.kt_at_lock_sd_nm_per_rad:.0f} N m/rad")
    for s in res.skipped:
        print(f"  skipped: {s}")
    for a in said:
        print(f"  assumed: {a}")
    for x in shifts:
        print(f"  {'warning: ' if x.moved_away_from_measured else ''}{x.describe()}")
    print(f"wrote {args.output} and {companion}" + (f" and {args.rrd}" if args.rrd else ""))
    return 0
