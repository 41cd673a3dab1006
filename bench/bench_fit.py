"""``rigreplay fit`` over the simulated matrix of bench/id_matrix.py: groups of three logs of one
tire on one rig, read without a sidewall-twist channel, fitted from a tire file whose values
are off (mu x1.15, C_T x1.8, stiffness law x1.3: the fit must find its way back).

Prints per group the error of mu_s, mu_c, C_T and the effective K_T at lock, whether each 95 %
interval holds the truth, and the fit's time; then the targets: |error| within 2 % (mu),
15 % (C_T), 10 % (K_T); coverage >= 90 %; three logs fitted in under 10 s.

    .venv/bin/python bench/bench_fit.py [--replicas N] [--folder DIR]
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import tomli_w

sys.path.insert(0, str(Path(__file__).resolve().parent))
import id_matrix as im  # noqa: E402

TARGETS = {"mu_s": 0.02, "mu_c": 0.02, "ct": 0.15, "kt": 0.10}
OFF = {"mu_s": 1.15, "mu_c": 1.15, "ct": 1.8, "kt": 1.3}


def wrong_start(doc: dict) -> dict:
    out = dict(doc)
    out["mu_s"], out["mu_c"] = doc["mu_s"] * OFF["mu_s"], doc["mu_c"] * OFF["mu_c"]
    out["ct_nms_per_rad"] = doc["ct_nms_per_rad"] * OFF["ct"]
    if "kt_table" in doc:
        out["kt_table"] = {**doc["kt_table"], "tangent_nm_per_rad": [x * OFF["kt"] for x in
                                                                    doc["kt_table"]["tangent_nm_per_rad"]]}
    else:
        out["kt_nm_per_rad"] = doc["kt_nm_per_rad"] * OFF["kt"]
    return out


class Table:
    """Rows of errors and interval coverage against the truth; the targets' verdict at the end."""

    def __init__(self, title: str):
        self.title, self.errs, self.cover, self.times = title, {x: [] for x in TARGETS}, {x: [] for x in TARGETS}, []
        self.rel_sd = {x: [] for x in TARGETS}  # the reported sd / the value: what the coverage costs
        print(f"\n== {title}\n{'case':34s} " + " ".join(f"{x + ' err':>10s} in95" for x in TARGETS) + "   time")

    def add(self, name: str, res, truth: dict, v_lock_mps: float, rig, seconds: float) -> None:
        from rigreplay.models.stability import tangent_kt_at

        self.times.append(seconds)
        p = res.parameters
        kt_fit = tangent_kt_at(res.tire, rig, v_lock_mps, normal_load_n=rig.normal_load_n)
        got = {"mu_s": (p["mu_s"].value, p["mu_s"].sd), "mu_c": (p["mu_c"].value, p["mu_c"].sd),
               "ct": (p["ct"].value, p["ct"].sd),
               "kt": (kt_fit, kt_fit * p["kt"].sd / p["kt"].value if p["kt"].sd else None)}
        row = []
        for x in TARGETS:
            val, sd = got[x]
            e = (val - truth[x]) / truth[x]
            inside = sd is not None and abs(val - truth[x]) <= 1.96 * sd
            if sd is not None:
                self.rel_sd[x].append(sd / abs(val))
            self.errs[x].append(e)
            self.cover[x].append(inside)
            row.append(f"{100 * e:+9.2f}% {'yes' if inside else ' NO':>4s}")
        print(f"{name:34s} " + " ".join(row) + f"  {seconds:5.1f}s"
              + ("" if all(q.state == "fitted" for k_, q in p.items() if k_ in TARGETS) else "  (not all fitted)"))

    def failed(self, name: str, why: str) -> None:
        for x in TARGETS:
            self.errs[x].append(np.inf)
            self.cover[x].append(False)
        print(f"{name:34s} FAILED: {why}")

    def verdict(self, max_time_s: float | None) -> bool:
        ok = True
        print(f"-- {self.title}")
        for x in TARGETS:
            e = np.abs(np.array(self.errs[x]))
            within = int((e <= TARGETS[x]).sum())
            cov = float(np.mean(self.cover[x]))
            ok &= within == e.size and cov >= 0.9
            print(f"{x:5s}: |error| mean {100 * e.mean():.2f} %, max {100 * e.max():.2f} % (target "
                  f"{100 * TARGETS[x]:.0f} %: {within}/{e.size}); 95 % interval coverage {100 * cov:.0f} % "
                  f"(target >= 90 %); reported sd median {100 * np.median(self.rel_sd[x] or [np.nan]):.2f} % of the value")
        if max_time_s is not None and self.times:
            print(f"fit time: median {np.median(self.times):.1f} s, max {max(self.times):.1f} s "
                  f"(target < {max_time_s:g} s)")
            ok &= max(self.times) < max_time_s
        return ok


def own_matrix(args) -> bool:
    from rigreplay.models import load_rig, load_tire
    from rigreplay.models.stability import tangent_kt_at
    from rigreplay.replay.fit import fit_logs

    table = Table("the project's simulator (bench/id_matrix.py), groups of 3 logs")
    for g in im.groups(args.replicas)[: args.groups]:
        logs = [im.make(c, args.folder) for c in g.cases]
        tire_f, rig_f, cmap = im.files(g.cases[0], args.folder)
        truth_tire, rig = load_tire(tire_f), load_rig(rig_f)
        start_f = args.folder / f"{g.name}.start.toml"
        start_f.write_text(tomli_w.dumps(wrong_start(im.tire_doc(g.cases[0].tire))))
        t0 = time.perf_counter()
        res = fit_logs(logs, load_tire(start_f), rig, channels=cmap)
        v_lock = im.truth(logs[0])["events"][0]["v_lock_mps"]
        truth = {"mu_s": truth_tire.mu_s, "mu_c": truth_tire.mu_c, "ct": truth_tire.ct_nms_per_rad,
                 "kt": tangent_kt_at(truth_tire, rig, v_lock, normal_load_n=rig.normal_load_n)}
        table.add(g.name, res, truth, v_lock, rig, time.perf_counter() - t0)
    return table.verdict(10.0)


def foreign_corpora(args) -> bool:
    """Each log of the corpora our simulator did not write (bench/foreign.py) alone, from its true
    tire file put off as above."""
    import tomllib

    import foreign
    from rigreplay.decoders.recording import open_recording
    from rigreplay.models import load_rig, load_tire
    from rigreplay.models.errors import ModelError
    from rigreplay.replay.analysis.events import find_events
    from rigreplay.replay.fit import fit_logs

    ok = True
    args.folder.mkdir(parents=True, exist_ok=True)
    for title, cases in foreign.corpora():
        table = Table(f"{title}, one log each")
        for c in cases:
            rig = load_rig(c.rig)
            start_f = args.folder / f"{c.name}.start.toml"
            start_f.write_text(tomli_w.dumps(wrong_start(tomllib.loads(c.tire.read_text()))))
            ev = find_events(open_recording(c.log, dbc=c.dbc, channels=c.channels))[0]
            truth = {"mu_s": c.params["mus"], "mu_c": c.params["muc"], "ct": c.params["CT"], "kt": c.params["KT"]}
            t0 = time.perf_counter()
            try:
                res = fit_logs([c.log], load_tire(start_f), rig, dbc=c.dbc, channels=c.channels)
            except ModelError as exc:
                table.failed(c.name, str(exc))
                continue
            table.add(c.name, res, truth, ev.v_lock_mps, rig, time.perf_counter() - t0)
        ok &= table.verdict(None)
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicas", type=int, default=1)
    ap.add_argument("--groups", type=int, default=None, help="only the first N groups")
    ap.add_argument("--folder", type=Path, default=Path("out/id_matrix"))
    ap.add_argument("--only", choices=("own", "foreign"), help="one corpus only")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    ok = True
    if args.only in (None, "foreign"):
        ok &= foreign_corpora(args)
    if args.only in (None, "own"):
        ok &= own_matrix(args)
    print("meets the targets" if ok else "MISSES a target")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
