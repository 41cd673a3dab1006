"""One self-contained HTML report (every image embedded as a base64 PNG): per event, the ring
speed measured vs model, σ(t) and σ(v) with v*; per batch, the summary table, Figure 4 with the
measured v* on it and the Figure 5 plane per tire. Optionally every figure also as a PNG or SVG
file in a folder. Maps data objects to markup only."""
from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

from ..analysis.result import measured_text, model_text
from ..atomic import atomic_path
from . import figures as F

# the summary table's columns in the report, with their headers (units in the headers)
TABLE_COLUMNS = (
    ("file", "log"), ("tire", "tire"), ("event", "event"), ("normal_load_n", "F_z [N]"), ("v_lock_mps", "v lock [m/s]"),
    ("status", "status"), ("v_star_measured_mps", "v* measured [m/s]"), ("v_star_measured_ci_low_mps", "95 % low [m/s]"),
    ("v_star_measured_ci_high_mps", "95 % high [m/s]"), ("v_star_model_mps", "v* model [m/s]"),
    ("v_star_difference_mps", "measured − model [m/s]"), ("mode_frequency_hz", "mode [Hz]"),
)
CSS = """body{font-family:'DejaVu Sans',Arial,sans-serif;margin:24px;max-width:1100px;color:#222}
h1{font-size:22px}h2{font-size:18px;border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}
h3{font-size:15px;margin-bottom:4px}table{border-collapse:collapse;font-size:12px;margin:8px 0}
td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}th{background:#f2f2f2}td.l,th.l{text-align:left}
figure{margin:8px 0 18px 0}figcaption{font-size:12px;color:#555}.note{color:#8a6d3b;font-size:12px}"""


@dataclass(frozen=True)
class Image:
    name: str  # a file stem, unique in the report
    caption: str
    png: bytes
    svg: str | None = None


def _stem(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _image(name: str, caption: str, fig, *, svg: bool) -> Image:
    svg_text = F.svg_text(_copy_for_svg(fig)) if svg else None
    return Image(name, caption, F.png_bytes(fig), svg_text)


def _copy_for_svg(fig):
    """A figure is closed once saved; pickling makes an independent copy to save twice."""
    import pickle

    return pickle.loads(pickle.dumps(fig))


def event_images(analysis, *, svg: bool = False) -> dict[int, list[Image]]:
    """Per event index: its ring-speed, σ(t) and σ(v) figures."""
    from ..analysis.picture import sigma_of_speed

    out = {}
    name = Path(analysis.recording.path).name
    for ea in analysis.events:
        i = ea.event.index
        stem = _stem(f"{name}_event{i}")
        label = f"{name}, event {i}"
        out[i] = [
            _image(f"{stem}_ring", f"{label}: ring speed measured and the model alongside",
                   F.ring_figure(ea, analysis.recording.frame, title=f"{label}: ring speed"), svg=svg),
            _image(f"{stem}_sigma_t", f"{label}: growth rate over time, measured and model",
                   F.sigma_t_figure(ea, title=f"{label}: growth rate σ(t)"), svg=svg),
            _image(f"{stem}_sigma_v", f"{label}: growth rate against drum speed with both v*",
                   F.sigma_v_figure(sigma_of_speed(ea), title=f"{label}: σ against drum speed"), svg=svg),
        ]
    return out


def batch_images(frame, curves, planes, *, svg: bool = False) -> list[Image]:
    out = [_image("v_star_per_test", "v* per test, labelled by file: measured with its 95 % interval, and model",
                  F.v_star_per_test_figure(frame), svg=svg)]
    if curves:
        out.append(_image("figure4_v_star_against_kt", "v* against K_T: each tire's model curve and its measured v*",
                          F.figure4(frame, curves), svg=svg))
    for p in planes:
        out.append(_image(_stem(f"figure5_{p.tire}"), f"{p.tire}: the model's v* over K_T × K_ST, events marked",
                          F.figure5(p), svg=svg))
    return out


def _img_tag(im: Image) -> str:
    b64 = base64.b64encode(im.png).decode("ascii")
    return (f'<figure id="{html.escape(im.name)}"><img src="data:image/png;base64,{b64}" '
            f'alt="{html.escape(im.caption)}"><figcaption>{html.escape(im.caption)}</figcaption></figure>')


def _cell(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return html.escape(str(v))


def summary_table(frame) -> str:
    head = "".join(f'<th class="{"l" if c in ("file", "tire", "status") else ""}">{html.escape(h)}</th>'
                   for c, h in TABLE_COLUMNS)
    rows = []
    for r in frame.iter_rows(named=True):
        cells = []
        for c, _ in TABLE_COLUMNS:
            v = Path(r[c]).name if c == "file" and r[c] else r.get(c)
            cells.append(f'<td class="{"l" if c in ("file", "tire", "status") else ""}">{_cell(v)}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


def document(*, title: str, frame, logs=(), batch_figures=()) -> str:
    """``logs``: (Analysis, its event_images) per analyzed log, in order."""
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    parts.append(f"<h2>Summary</h2><p>{frame['file'].n_unique()} log(s), {frame.height} row(s).</p>"
                 + summary_table(frame))
    if batch_figures:
        parts.append("<h2>Across the tests</h2>" + "".join(_img_tag(im) for im in batch_figures))
    for a, images in logs:
        name = Path(a.recording.path).name
        parts.append(f"<h2>{html.escape(name)}</h2><p>{html.escape(a.tire.name)} on {html.escape(a.rig.name)}, "
                     f"{a.recording.duration_s:.2f} s, {len(a.events)} braking event(s)</p>")
        parts.extend(f"<p class='note'>{html.escape(note)}</p>" for note in a.notes)
        for ea in a.events:
            s = ea.summary()
            parts.append(f"<h3>event {ea.event.index}: lock at {s.v_lock_mps:.2f} m/s — v* measured "
                         f"{html.escape(measured_text(s))}, model {html.escape(model_text(s))}</h3>")
            parts.extend(_img_tag(im) for im in images.get(ea.event.index, []))
    parts.append("<p class='note'>rigreplay report; images drawn with matplotlib (Agg), embedded as PNG.</p>"
                 "</body></html>")
    return "\n".join(parts)


def write_report(path: Path, html_text: str, images: list[Image], *, png_dir: Path | None = None,
                 svg_dir: Path | None = None) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(html_text, encoding="utf-8")
    for folder, kind in ((png_dir, "png"), (svg_dir, "svg")):
        if folder is None:
            continue
        folder.mkdir(parents=True, exist_ok=True)
        for im in images:
            with atomic_path(folder / f"{im.name}.{kind}") as tmp:
                if kind == "png":
                    tmp.write_bytes(im.png)
                else:
                    tmp.write_text(im.svg or "", encoding="utf-8")
