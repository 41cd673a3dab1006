"""Set-up mistakes on logs the project's simulator did not write (bench/foreign.py: the foreign
corpus, the independent generator's matrix and its friction laws): each log analyzed with its
own files, then with the tire file's K_T doubled, its mu_s and mu_c at 0.7x, and with the ring
and hub channels swapped in the map. For each run: is v* measured right (within max(0.25 m/s,
5 %) of the truth, or a status that bounds it correctly), is the model's v* right, and where
either is wrong, does a warning (a model_* check, ring_hub_swapped) say so? A wrong answer
without such a warning is silent: the count the target puts at zero.

    .venv/bin/python bench/bench_setup_mistakes.py [--cases N]
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import tomllib
from pathlib import Path

os.environ.setdefault("NUMBA_CPU_NAME", "generic")  # the kernels `make setup` compiled
sys.path.insert(0, str(Path(__file__).resolve().parent))
import foreign  # noqa: E402

SAYS_WHY = ("model_", "ring_hub_swapped")


def _right(v, truth) -> bool:
    return v is not None and truth is not None and abs(v - truth) <= max(0.25, 0.05 * truth)


def _measured_right(e, truth) -> bool:
    st, b = str(e.v_star_measured_status), e.v_star_measured_bound_mps
    if st == "measured":
        return _right(e.v_star_measured_mps, truth)
    if st == "above":
        return truth is None or b is None or truth >= b - max(0.25, 0.05 * b)
    if st == "below":
        return truth is not None and (b is None or truth <= b + max(0.25, 0.05 * b))
    return True  # not_observable, stable_above_floor, inconclusive, nonlinear: no value claimed


def _tire_variant(src: Path, out: Path, kind: str) -> Path:
    doc = tomllib.loads(src.read_text())
    if kind == "kt x2":
        if "kt_table" in doc:
            doc["kt_table"]["tangent_nm_per_rad"] = [2 * x for x in doc["kt_table"]["tangent_nm_per_rad"]]
        else:
            doc["kt_nm_per_rad"] = 2 * doc["kt_nm_per_rad"]
    elif kind == "mu x0.7":
        doc["mu_s"], doc["mu_c"] = 0.7 * doc["mu_s"], 0.7 * doc["mu_c"]
    import tomli_w

    out.write_text(tomli_w.dumps(doc))
    return out


def _swapped_map(src: Path, out: Path) -> Path:
    text = src.read_text()
    text = text.replace("[roles.ring_speed_radps]", "[roles.__ring__]").replace(
        "[roles.wheel_speed_radps]", "[roles.ring_speed_radps]").replace("[roles.__ring__]", "[roles.wheel_speed_radps]")
    out.write_text(text)
    return out


def run(case, mistake: str, tmp: Path):
    from rigreplay.replay.logs import LogOptions, analyze_log

    tire, channels = case.tire, case.channels
    if mistake in ("kt x2", "mu x0.7"):
        tire = _tire_variant(case.tire, tmp / f"{case.name}_{re.sub('[^a-z0-9]', '', mistake)}.toml", mistake)
    elif mistake == "swapped ring/hub":
        channels = _swapped_map(case.channels, tmp / f"{case.name}_swapped.toml")
    a = analyze_log(case.log, LogOptions(tire=tire, rig=case.rig, dbc=case.dbc, channels=channels))
    s = a.summary()
    said = sorted({w.code for w in s.warnings if w.code.startswith(SAYS_WHY)})
    out = []
    for e in s.events:
        meas_ok, model_ok = _measured_right(e, case.v_star_mps), _right(e.v_star_model_mps, case.v_star_mps) \
            or (case.v_star_mps is None and e.v_star_model_mps is None)
        wrong = not (meas_ok and model_ok)
        out.append((e.event, str(e.v_star_measured_status), e.v_star_measured_mps, e.v_star_model_mps, meas_ok,
                    model_ok, said, wrong and not said))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=None, help="the first N cases of each corpus")
    args = ap.parse_args()
    mistakes = ("none", "kt x2", "mu x0.7", "swapped ring/hub")
    silent = runs = 0
    with tempfile.TemporaryDirectory() as d:
        for title, cases in foreign.corpora():
            print(f"\n{title}\n")
            print("| case | mistake | truth v* | status | measured | model | measured right | model right | "
                  "warnings that say why | silent wrong |")
            print("|---|---|---|---|---|---|---|---|---|---|")
            for case in cases[: args.cases]:
                for m in mistakes:
                    try:
                        rows = run(case, m, Path(d))
                    except Exception as exc:  # noqa: BLE001 -- an error is an answer too (never a wrong number)
                        print(f"| {case.name} | {m} | | error: {type(exc).__name__}: {str(exc)[:60]} | | | | | | no |")
                        continue
                    for ev, st, v, vm, mo, ko, said, sil in rows:
                        runs += 1
                        silent += sil
                        t = "-" if case.v_star_mps is None else f"{case.v_star_mps:.2f}"
                        f = (lambda x: "-" if x is None else f"{x:.2f}")
                        print(f"| {case.name}#{ev} | {m} | {t} | {st} | {f(v)} | {f(vm)} | {'yes' if mo else 'NO'} | "
                              f"{'yes' if ko else 'NO'} | {', '.join(said) or '-'} | {'SILENT' if sil else 'no'} |")
    print(f"\n{runs} runs, {silent} silent wrong answers (target 0)")


if __name__ == "__main__":
    main()
