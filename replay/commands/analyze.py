"""``rigreplay analyze``: per braking event, v* from the data and from the model."""
from __future__ import annotations

import argparse

from ._log_args import add_log_arguments, analyze_args, print_summary, strict_code

HELP = "find the braking events in a log and estimate v* from the data and from the model"
DESCRIPTION = """\
For each braking event (brake apply, wheel lock, drum stop): run the model beside it (driven
by the measured drum speed and load, seeded from the measured state at lock), measure the
amplitude of the torsional mode in the ring speed after lock, fit its growth rate sigma(v)
over the whole event, and find the de-stabilizing speed v* where sigma turns positive; beside
it, the model's Hopf speed at the event's load. What the data show is a status:
  measured            v* with a 95 % interval
  above               sigma > 0 from the lock on: v* >= a bound (test from a higher speed)
  below               sigma < 0 down to where the data end, above the floor: v* <= a bound
  not_observable      the mode went into the sensor noise before it could turn
  stable_above_floor  sigma < 0 down to the 1 m/s floor
  inconclusive        sigma turns, but its 95 % interval is wider than the event's speeds
  nonlinear           too large for the linear growth rate, and the nonlinear model did not fit
Large oscillations (the ring's swing R A beyond 0.4 x the drum speed) are estimated with the
nonlinear model itself (C_T fitted to the amplitude over the event; method in the output).
(docs/estimation.md explains the method.)

--json prints per event: t_lock_s, t_rest_s (the hub at rest: the analyses start there), v_lock_mps, normal_load_n, v_star_measured_status,
v_star_measured_mps (null unless measured), v_star_measured_ci_mps, v_star_measured_bound_mps,
amplitude_to_noise, v_star_model_mps, v_star_model_ci_mps, peak growth rates, the mode
frequency, and a note on what the data show.

examples:
  rigreplay analyze sample_logs/tire2_v10.blf
  rigreplay analyze sample_logs/tire1_v10.asc --json
  rigreplay analyze my_rig.mcap --tire my_tire.toml --rig my_rig.toml --channels my_map.toml
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``analyze``: the log's arguments and ``--json``."""
    add_log_arguments(p)
    p.add_argument("--json", action="store_true", help="print the results as JSON")


def run(args: argparse.Namespace) -> int:
    """``analyze``: analyzes the log and prints the summary (or its JSON); exit status 0, 4 with
    ``--strict`` when anything warned."""
    from ..analysis.result import to_json
    from ..serialise import dumps

    analysis, _ = analyze_args(args)
    if args.json:
        print(dumps(to_json(analysis.summary())))
    else:
        print_summary(analysis)
    return strict_code(args, analysis)
