"""Many logs, one answer: analyse every log (in parallel: local processes or a Dask cluster),
one summary row per event, a Markdown report, and a comparison .rrd.

- A job is ``analyse_one(path, options)``: a plain, picklable function, so the same work runs
  in a ``ProcessPoolExecutor`` or on ``dask.distributed`` workers with identical results.
- A log that cannot be read is a row with its error, never the end of the batch.
- Re-running skips logs whose results are up to date: the cache key hashes the log's bytes,
  the tire/rig/DBC/channel-map files the job used, the options and rigreplay's version.
- Outputs are written atomically, rows in a deterministic order (file, event).
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

from .analysis.oscillation import STATUSES
from .atomic import atomic_path

VERSION = "3"  # bump when results change meaning: invalidates every cached result

@dataclass(frozen=True)
class BatchOptions:
    tire: str | None = None
    rig: str | None = None
    dbc: str | None = None
    channels: str | None = None
    rrd_dir: str | None = None  # write per-log .rrd files here when set


COLUMNS = ["file", "tire", "test_id", "event", "normal_load_n", "v0_mps", "v_lock_mps", "v_star_measured_mps",
           "v_star_measured_ci_low_mps", "v_star_measured_ci_high_mps", "v_star_measured_bound_mps", "amplitude_to_noise",
           "v_star_model_mps", "v_star_difference_mps",
           "peak_sigma_measured_per_s", "peak_sigma_model_per_s", "mode_frequency_hz", "kt_effective_nm_per_rad",
           "status", "error", "warnings", "tire_file", "rig_file"]


def expand(inputs: list[str]) -> list[Path]:
    """Files, folders (recursively: every file rigreplay can read, hidden ones — such as
    half-written outputs — left out) and globs -> sorted, unique logs."""
    from ..decoders.formats import is_log

    found: set[Path] = set()
    for item in inputs:
        matches = [Path(m) for m in glob.glob(item, recursive=True)] if glob.has_magic(item) else [Path(item)]
        if not matches:
            raise FileNotFoundError(2, "No such file or directory (nor a matching glob)", item)
        for m in matches:
            if m.is_dir():
                found |= {p for p in m.rglob("*") if p.is_file() and is_log(p) and not p.name.startswith(".")}
            else:
                found.add(m)  # named explicitly (a missing one becomes an error row)
    return sorted(found, key=lambda p: str(p))


def _digest(paths: list[Path | None], extra: dict) -> str:
    h = hashlib.sha256()
    for p in paths:
        if p is not None and p.exists():
            h.update(str(p.name).encode())
            h.update(p.read_bytes())
    h.update(json.dumps(extra, sort_keys=True).encode())
    h.update(VERSION.encode())
    return h.hexdigest()[:32]


def cache_key(path: Path, opt: BatchOptions) -> str:
    """What the result of this log depends on: its bytes, its sidecars and parameter files, options."""
    from ..decoders.errors import DecodeError
    from ..decoders.formats import format_of, manifest_path
    from ..decoders.recording import read_manifest

    deps: list[Path | None] = [path, manifest_path(path)]
    for f in (opt.tire, opt.rig, opt.dbc, opt.channels):
        deps.append(Path(f) if f else None)
    try:
        meta = read_manifest(path)
    except DecodeError:  # hashed all the same; the job reports it
        meta = {}
    for key in ("tire_file", "rig_file", "dbc"):
        if meta.get(key):
            deps.append(path.parent / meta[key])
    if not format_of(path).metadata_in_sidecar or not meta:
        deps += sorted(path.parent.glob("*.dbc"))
        deps += sorted(path.parent.glob("**/*.toml"))  # tire/rig files named in MCAP metadata live nearby
    return _digest(deps, {k: v for k, v in asdict(opt).items() if k != "rrd_dir"} | {"rrd": bool(opt.rrd_dir)})


def _error_row(path: Path, status: str, what: str) -> dict:
    row = {c: None for c in COLUMNS}
    row.update(file=str(path), status=status, error=what)
    return row


def rrd_names(paths: list[Path]) -> dict[str, str]:
    """Per-log .rrd file names, unique across folders: the path below the logs' common folder,
    separators and dots as underscores (rig_logs/a/t1.blf, rig_logs/b/t1.blf -> a_t1_blf.rrd, b_t1_blf.rrd)."""
    if not paths:
        return {}
    absolute = [p.resolve() for p in paths]
    root = Path(os.path.commonpath([str(a.parent) for a in absolute]))
    return {str(p): "_".join(a.relative_to(root).parts).replace(".", "_") + ".rrd" for p, a in zip(paths, absolute)}


def analyse_one(path: str, opt: BatchOptions, rrd_name: str | None = None) -> list[dict]:
    """Rows for one log (one per event; one row when it has none or cannot be read); with
    ``opt.rrd_dir``, also its .rrd as ``rrd_name`` there."""
    from ..decoders.recording import open_recording
    from ..models.stability import tangent_kt_at
    from .analysis.analyze import analyze, resolve_parameters
    from .errors import describe, user_errors

    p = Path(path)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rec = open_recording(p, dbc=opt.dbc, channels=opt.channels)
            tire, rig = resolve_parameters(rec, opt.tire, opt.rig)
            analysis = analyze(rec, tire, rig)
        warned = "; ".join(dict.fromkeys(str(w.message) for w in caught))
        if opt.rrd_dir:
            from .rerun_out.rrd_file import write_rrd

            write_rrd(analysis, Path(opt.rrd_dir) / (rrd_name or p.name.replace(".", "_") + ".rrd"))
    except user_errors() as exc:
        return [_error_row(p, "error", describe(exc))]
    except Exception as exc:  # a bug must not end the batch either; the row says what happened
        return [_error_row(p, "internal error", f"{type(exc).__name__}: {exc}")]
    s = analysis.summary()
    if not s["events"]:
        row = _error_row(p, "no event", None)
        row["warnings"] = warned or None
        row.update(tire=s["tire"], test_id=s["test_id"], tire_file=analysis.tire.source, rig_file=analysis.rig.source)
        return [row]
    rows = []
    for e in s["events"]:
        ci = e["v_star_measured_ci_mps"] or [None, None]
        v_ref = e["v_star_model_mps"] or e["v_lock_mps"]
        rows.append({
            "file": str(p), "tire": s["tire"], "test_id": s["test_id"], "event": e["event"],
            "normal_load_n": e["normal_load_n"], "v0_mps": e["v0_mps"], "v_lock_mps": e["v_lock_mps"],
            "v_star_measured_mps": e["v_star_measured_mps"], "v_star_measured_ci_low_mps": ci[0],
            "v_star_measured_ci_high_mps": ci[1], "v_star_measured_bound_mps": e["v_star_measured_bound_mps"],
            "amplitude_to_noise": e["amplitude_to_noise"], "v_star_model_mps": e["v_star_model_mps"],
            "v_star_difference_mps": e["v_star_difference_mps"],
            "peak_sigma_measured_per_s": e["peak_sigma_measured_per_s"],
            "peak_sigma_model_per_s": e["peak_sigma_model_per_s"], "mode_frequency_hz": e["mode_frequency_hz"],
            "kt_effective_nm_per_rad": tangent_kt_at(analysis.tire, analysis.rig, v_ref, normal_load_n=e["normal_load_n"]),
            # what the data show (analysis.oscillation.STATUSES); a log that ends mid-event says so in warnings
            "status": e["v_star_measured_status"],
            "error": None,
            "warnings": "; ".join(w for w in (warned, None if e["t_stop_s"] is not None else
                                               "the log ends before the drum stops") if w) or None,
            "tire_file": analysis.tire.source,
            "rig_file": analysis.rig.source,
        })
    return rows


# ---------------------------------------------------------------- running the jobs


def _run_local(paths: list[Path], opt: BatchOptions, names: dict[str, str], workers: int, on_done) -> dict[str, list[dict]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    out: dict[str, list[dict]] = {}
    if workers <= 1:
        for p in paths:
            out[str(p)] = analyse_one(str(p), opt, names.get(str(p)))
            on_done(p)
        return out
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futs = {pool.submit(analyse_one, str(p), opt, names.get(str(p))): p for p in paths}
        for f in as_completed(futs):
            p = futs[f]
            try:
                out[str(p)] = f.result()
            except Exception as exc:  # the worker itself died (e.g. out of memory)
                out[str(p)] = [_error_row(p, "internal error", f"worker failed: {type(exc).__name__}: {exc}")]
            on_done(p)
    return out


def _run_dask(paths: list[Path], opt: BatchOptions, names: dict[str, str], address, on_done) -> dict[str, list[dict]]:
    from distributed import Client, as_completed

    client = address if isinstance(address, Client) else Client(address)
    try:
        futs = client.map(analyse_one, [str(p) for p in paths], [opt] * len(paths), [names.get(str(p)) for p in paths],
                          pure=False)
        back = {f.key: p for f, p in zip(futs, paths)}
        out: dict[str, list[dict]] = {}
        for f in as_completed(futs):
            p = back[f.key]
            try:
                out[str(p)] = f.result()
            except Exception as exc:
                out[str(p)] = [_error_row(p, "internal error", f"worker failed: {type(exc).__name__}: {exc}")]
            on_done(p)
        return out
    finally:
        if not isinstance(address, Client):
            client.close()


@dataclass(frozen=True)
class BatchResult:
    rows: list[dict]
    analysed: int
    skipped: int  # up to date in the cache
    outputs: dict[str, Path]


def run_batch(inputs: list[str], out_dir: str | Path, *, opt: BatchOptions = BatchOptions(), workers: int = 1,
              scheduler=None, force: bool = False, progress: bool = True) -> BatchResult:
    from tqdm import tqdm

    out_dir = Path(out_dir)
    out_abs = out_dir.resolve()
    # the batch's own outputs (summary.csv is a python-can format) are never inputs
    paths = [p for p in expand(inputs) if not p.resolve().is_relative_to(out_abs)]
    cache_dir = out_dir / "cache"
    cache_dir.mkdir(parents=True, exist_ok=True)
    keys = {str(p): cache_key(p, opt) for p in paths}
    names = rrd_names(paths)
    results: dict[str, list[dict]] = {}
    todo = []
    for p in paths:
        hit = cache_dir / f"{keys[str(p)]}.json"
        if not force and hit.exists() and (not opt.rrd_dir or (Path(opt.rrd_dir) / names[str(p)]).exists()):
            results[str(p)] = json.loads(hit.read_text())
        else:
            todo.append(p)
    bar = tqdm(total=len(todo), unit="log", desc="analysing", disable=not progress or not todo)

    def done(_p):
        bar.update(1)

    try:
        if todo:
            fresh = (_run_dask(todo, opt, names, scheduler, done) if scheduler is not None
                     else _run_local(todo, opt, names, workers, done))
            for path, rows in fresh.items():
                results[path] = rows
                with atomic_path(cache_dir / f"{keys[path]}.json") as tmp:
                    tmp.write_text(json.dumps(rows))
    finally:
        bar.close()
    rows = [r for p in paths for r in results[str(p)]]
    rows.sort(key=lambda r: (r["file"], -1 if r["event"] is None else r["event"]))
    outputs = write_outputs(rows, out_dir)
    return BatchResult(rows, len(todo), len(paths) - len(todo), outputs)


# ---------------------------------------------------------------- outputs


def summary_frame(rows: list[dict]):
    import polars as pl

    schema = {c: pl.Float64 for c in COLUMNS}
    schema.update(file=pl.Utf8, tire=pl.Utf8, test_id=pl.Utf8, event=pl.Int64, status=pl.Utf8, error=pl.Utf8, warnings=pl.Utf8,
                  tire_file=pl.Utf8, rig_file=pl.Utf8)
    return pl.DataFrame([{c: r.get(c) for c in COLUMNS} for r in rows], schema=schema, orient="row")


RESULT_STATUSES = list(STATUSES)


def report_markdown(frame) -> str:
    import polars as pl

    lines = ["# rigreplay batch report", ""]
    ok = frame.filter(pl.col("status").is_in(RESULT_STATUSES))
    lines += [f"{frame['file'].n_unique()} logs, {ok.height} braking events, "
              f"{frame.filter(pl.col('status') == 'error').height} unreadable logs.", ""]
    if ok.height:
        lines += ["| tire | events | v* measured | v* above the test | v* below the data | not observable | "
                  "stable above floor | v* measured [m/s] | v* model [m/s] | measured - model [m/s] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for tire in sorted(ok["tire"].unique().to_list()):
            t = ok.filter(pl.col("tire") == tire)
            unst = t.filter(pl.col("v_star_measured_mps").is_not_null())

            def fmt(col, frame=unst):
                s = frame[col].drop_nulls()
                return "-" if s.is_empty() else f"{s.mean():.2f}" + (f" ± {s.std():.2f}" if s.len() > 1 else "")

            counts = " | ".join(str(t.filter(pl.col("status") == st).height) for st in STATUSES)
            lines.append(f"| {tire} | {t.height} | {counts} | {fmt('v_star_measured_mps')} | "
                         f"{fmt('v_star_model_mps', t)} | {fmt('v_star_difference_mps')} |")
        lines.append("")
    bad = frame.filter(~pl.col("status").is_in(RESULT_STATUSES))
    if bad.height:
        lines += ["## Logs without a result", ""]
        lines += [f"- `{r['file']}`: {r['status']}" + "".join(f": {r[k]}" for k in ("error", "warnings") if r[k])
                  for r in bad.iter_rows(named=True)]
    return "\n".join(lines) + "\n"


def write_outputs(rows: list[dict], out_dir: Path) -> dict[str, Path]:
    frame = summary_frame(rows)
    outs = {"parquet": out_dir / "summary.parquet", "csv": out_dir / "summary.csv",
            "report": out_dir / "report.md", "rrd": out_dir / "comparison.rrd"}
    with atomic_path(outs["parquet"]) as tmp:
        frame.write_parquet(tmp)
    with atomic_path(outs["csv"]) as tmp:
        frame.write_csv(tmp)
    report = report_markdown(frame)
    with atomic_path(outs["report"]) as tmp:
        tmp.write_text(report)
    from .rerun_out.comparison import write_comparison

    write_comparison(frame, outs["rrd"], report=report)
    return outs


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 8))
