"""The validation corpus at ``../shared/foreign_logs/``: braking tests written by an independent
simulator (another rig's CAN layout and units), each with its true parameters. Every estimator
bench reports its table on it beside its own generators (see bench_vstar, bench_alongside,
bench_fit). Absent on a machine without ../shared: ``cases()`` is then empty.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

FOLDER = Path(__file__).resolve().parents[1].parent / "shared" / "foreign_logs"


@dataclass(frozen=True)
class ForeignCase:
    name: str
    log: Path
    dbc: Path
    channels: Path
    tire: Path
    rig: Path
    v_star_mps: float | None
    lock_time_s: float  # the hub at 0.05 rad/s in the simulation: the end of the approach
    params: dict  # KT, CT, mus, muc, ... as the corpus names them
    v0_mps: float


def cases(folder: Path = FOLDER) -> list[ForeignCase]:
    out = []
    for truth in sorted(folder.glob("*.truth.json")):
        name = truth.name[: -len(".truth.json")]
        t = json.loads(truth.read_text())
        out.append(ForeignCase(name, folder / f"{name}.blf", folder / "daq_rig.dbc", folder / "channels.toml",
                               folder / f"{name}.tire.toml", folder / f"{name}.rig.toml", t.get("v_star_mps"),
                               float(t["lock_time_s"]), t["params"], float(t["v0_mps"])))
    return out


INDEP_FOLDER = Path(__file__).resolve().parents[1] / "out" / "indep_corpus"


def corpora() -> list[tuple[str, list[ForeignCase]]]:
    """Every corpus the project's simulator did not write, titled: ../shared/foreign_logs (when
    present) and the one bench/indep_sim.py generates (made on first use, then cached)."""
    import indep_sim

    out = []
    if cases():
        out.append(("the foreign corpus (../shared/foreign_logs/, an independent simulator)", cases()))
    out.append(("the independent generator (bench/indep_sim.py: solve_ivp, its own lock and sensors)",
                cases(indep_sim.generate(INDEP_FOLDER))))
    return out
