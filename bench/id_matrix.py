"""The simulated test matrix for identification and the model alongside (issue: the channels a
rig really has). Logs written with ``rigreplay simulate`` (the CLI, in process), read through
a channel map that maps no sidewall twist (the paper's rig measures none): ``NO_TWIST_MAP``.

Axes: tire (tire 1, tire 2 with its stiffness table, constant K_T 5000 / 13000 / 20000 on
tire 2's other values, and a tire with other friction and damping: mu_s 0.9, mu_c 0.5,
C_T 2.5), brake shape (ramp, step, exponential), normal load 1800 / 2100 / 2600 N, drum mass
250 / 400 / 800 kg, compliant and rigid suspension, v0 10 / 14 m/s; seeds all different.
A *group* is three logs of one tire on one rig (other seeds, v0 and brake shapes): what
``rigreplay fit`` is given. Two more groups (``VARIANT_GROUPS``, after the replicas) use the
simulator's opt-in lock transitions and sensor variants (models/rigtest.py, ``rigreplay simulate
--help``): K_T 10000 locked by the kinematic approach (20 and 60 ms) and by a constant hub
deceleration; tire 2 with brake-pad stiction, brake-torque overshoot, and a 100 ms kinematic lock
seen through the foreign corpus's sensors (speed range 31.4 rad/s, load ripple, ring low-pass).
"""
from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_logs"
NO_TWIST_MAP = "[roles.ring_twist_rad]\nsources = []  # this rig measures no sidewall twist\n"
SHAPES = ("ramp", "step", "exponential")
TIRES = ("tire2", "tire1", "kt5000", "kt13000", "kt20000", "other")


@dataclass(frozen=True)
class Case:
    name: str
    tire: str
    brake_shape: str
    load_n: float
    drum_mass_kg: float
    suspension: str
    v0_mps: float
    seed: int
    flags: tuple[str, ...] = ()  # more `rigreplay simulate` flags (lock model, sensor variants)


@dataclass(frozen=True)
class Group:
    name: str
    cases: tuple[Case, ...]


def _case(tire, shape, load, mass, susp, v0, seed, tag="", flags=()) -> Case:
    return Case(f"{tire}_{shape[:4]}_f{load:g}_m{mass:g}_{susp[:4]}_v{v0:g}_s{seed}" + (f"_{tag}" if tag else ""),
                tire, shape, load, mass, susp, v0, seed, tuple(flags))


KINEMATIC = ("--lock-model", "kinematic", "--lock-tau-ms")
# group name -> (tire, [(brake shape, v0, tag, flags)]), on the sample rig (F_z 2100 N, M 400 kg, compliant)
VARIANT_GROUPS = {
    "lock": ("kt10000", [("ramp", 10.0, "kin20ms", (*KINEMATIC, "20")), ("ramp", 14.0, "kin60ms", (*KINEMATIC, "60")),
                         ("ramp", 10.0, "decel300", ("--lock-model", "decel", "--hub-decel-radps2", "300"))]),
    "sensors": ("tire2", [("step", 10.0, "stiction", ("--lock-model", "stiction", "--brake-max-nm", "700",
                                                      "--static-brake-torque-nm", "720")),
                          ("ramp", 14.0, "overshoot", ("--lock-model", "overshoot", "--brake-max-nm", "900")),
                          ("ramp", 10.0, "kin100ms_foreign", (*KINEMATIC, "100", "--speed-range-radps", "31.4",
                                                              "--load-ripple-n", "10", "--ring-lowpass-hz", "60"))]),
}


def groups(replicas: int = 1) -> list[Group]:
    """Every tire on every (load, mass, suspension) level in turn; each group's three logs use
    the three brake shapes and two speeds. 12 groups (36 logs) per replica, then the 2 VARIANT_GROUPS."""
    loads, masses, susps = (1800.0, 2100.0, 2600.0), (250.0, 400.0, 800.0), ("compliant", "rigid")
    out = []
    for r in range(replicas):
        for i, (tire, susp) in enumerate(itertools.product(TIRES, susps)):
            load, mass = loads[(i + r) % 3], masses[(i // 2 + r) % 3]
            seed0 = 5000 + 100 * r + 10 * i
            cases = tuple(_case(tire, shape, load, mass, susp, (10.0, 14.0)[(j + i) % 2], seed0 + j)
                          for j, shape in enumerate(SHAPES))
            out.append(Group(f"{tire}_f{load:g}_m{mass:g}_{susp[:4]}_r{r}", cases))
    for i, (tag, (tire, variants)) in enumerate(VARIANT_GROUPS.items()):
        cases = tuple(_case(tire, shape, 2100.0, 400.0, "compliant", v0, 5900 + 10 * i + j, vtag, flags)
                      for j, (shape, v0, vtag, flags) in enumerate(variants))
        out.append(Group(f"{tire}_f2100_m400_comp_{tag}", cases))
    return out


def tire_doc(tire: str) -> dict:
    base = "tire1" if tire == "tire1" else "tire2"
    doc = tomllib.loads((SAMPLES / "tires" / f"{base}.toml").read_text())
    if tire.startswith("kt"):
        doc.pop("kt_table", None)
        doc["kt_nm_per_rad"] = float(tire[2:])
    if tire == "other":
        doc.pop("kt_table", None)
        doc.update(kt_nm_per_rad=9000.0, mu_s=0.9, mu_c=0.5, ct_nms_per_rad=2.5)
    doc["name"] = f"id-{tire}"
    return doc


def rig_doc(c: Case) -> dict:
    doc = tomllib.loads((SAMPLES / "rig.toml").read_text())
    doc.update(drum_mass_kg=c.drum_mass_kg, suspension=c.suspension, normal_load_n=c.load_n,
               name=f"dyno-{c.suspension}-m{c.drum_mass_kg:g}-f{c.load_n:g}")
    return doc


def files(c: Case, folder: Path) -> tuple[Path, Path, Path]:
    """(tire, rig, channel map) files of a case, written once."""
    folder.mkdir(parents=True, exist_ok=True)
    tire_file, rig_file = folder / f"{c.tire}.tire.toml", folder / f"{c.name}.rig.toml"
    tire_file.write_text(tomli_w.dumps(tire_doc(c.tire)))
    rig_file.write_text(tomli_w.dumps(rig_doc(c)))
    cmap = folder / "no_twist.channels.toml"
    cmap.write_text(NO_TWIST_MAP)
    return tire_file, rig_file, cmap


def make(c: Case, folder: Path, *, suffix: str = ".blf") -> Path:
    """The case's log (made once; reused while its truth sidecar exists)."""
    from rigreplay.replay.cli import main

    log = folder / f"{c.name}{suffix}"
    tire_file, rig_file, _ = files(c, folder)
    if Path(f"{log}.truth.json").exists():
        return log
    rc = main(["simulate", "--tire", str(tire_file), "--rig", str(rig_file), "-o", str(log),
               "--v0-mps", f"{c.v0_mps:g}", "--seed", str(c.seed), "--brake-shape", c.brake_shape, *c.flags])
    if rc != 0:
        raise RuntimeError(f"simulate failed for {c.name}")
    return log


def truth(log: Path) -> dict:
    return json.loads(Path(f"{log}.truth.json").read_text())
