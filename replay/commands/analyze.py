"""``rigreplay analyze``: per braking event, v* from the data and from the model."""
from __future__ import annotations

import argparse
import json

from ._log_args import add_log_arguments, analyse, print_summary

HELP = "find the braking events in a log and estimate v* from the data and from the model"
DESCRIPTION = """\
For each braking event (brake apply, wheel lock, drum stop): run the model beside it (driven
by the measured drum speed and load, seeded from the measured state at lock), isolate the
torsional mode of the measured ring speed, estimate its growth rate sigma_meas(t) and the
de-stabilizing speed v* where sigma_meas turns positive (with a 95 % interval), and the
model's Hopf speed at the event's load.

--json prints per event: t_lock_s, v_lock_mps, normal_load_n, v_star_measured_mps (null when
none), v_star_measured_ci_mps, v_star_model_mps, v_star_model_ci_mps, peak growth rates, the
mode frequency, and a note on how v* was found (or why not).

examples:
  rigreplay analyze sample_logs/tire2_v10.blf
  rigreplay analyze sample_logs/tire1_v10.asc --json
  rigreplay analyze my_rig.mcap --tire my_tire.toml --rig my_rig.toml --channels my_map.toml
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_log_arguments(p)
    p.add_argument("--json", action="store_true", help="print the results as JSON")


def run(args: argparse.Namespace) -> int:
    analysis, _ = analyse(args)
    if args.json:
        print(json.dumps(analysis.summary(), indent=2))
    else:
        print_summary(analysis)
    return 0
