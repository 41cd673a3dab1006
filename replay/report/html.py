"""One self-contained HTML report (every image embedded as a base64 PNG at twice the density it
is shown at): per event, the drum and ring speed against time, the ring speed measured vs model,
σ(t) and σ(v) with v*; per batch, the summary table (each unit at its own decimals: report/numbers.py), Figure 4 with the
measured v* on it and the Figure 5 plane once per distinct plane. Optionally every figure also as
a PNG or SVG file in a folder. Maps data objects to markup only."""
from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

from ..analysis.result import STATUS_WORDS, Status, measured_text, model_text
from ..atomic import atomic_path
from ..batch_table import rows_of
from . import figures as F

# the summary table's columns in the report, with their headers (units in the headers)
TABLE_COLUMNS = (
    ("file", "log"), ("tire", "tire"), ("test_id", "test"), ("test_start_utc", "start [UTC]"), ("event", "event"),
    ("normal_load_n", "F<sub>z</sub> [N]"),
    ("v_lock_mps", "v lock [m/s]"),
    ("status", "status"), ("v_star_measured_mps", "v* measured [m/s]"), ("v_star_measured_ci_low_mps", "95 % low [m/s]"),
    ("v_star_measured_ci_high_mps", "95 % high [m/s]"), ("v_star_model_mps", "v* model [m/s]"),
    ("v_star_difference_mps", "measured − model [m/s]"), ("mode_frequency_hz", "mode [Hz]"),
)
CSS = """body{font-family:'DejaVu Sans',Arial,sans-serif;margin:24px;max-width:1100px;color:#222}
h1{font-size:22px}h2{font-size:18px;border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}
h3{font-size:15px;margin-bottom:4px}table{border-collapse:collapse;font-size:12px;margin:8px 0}
td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}th{background:#f2f2f2;cursor:pointer}td.l,th.l{text-align:left}
th[data-dir=up]::after{content:" ▲"}th[data-dir=down]::after{content:" ▼"}
figure{margin:8px 0 18px 0}figcaption{font-size:12px;color:#555}.note{color:#8a6d3b;font-size:12px}
img{width:100%;max-width:1000px;height:auto}
.banner{border-left:5px solid #d9a400;background:#fff8e1;padding:6px 10px;margin:6px 0;font-size:13px}
.banner.error{border-left-color:#c62828;background:#fdecea}"""
HEADER_HTML = ("F<sub>z</sub>",)  # headers written as markup (the rest are escaped)


@dataclass(frozen=True)
class Image:
    """One figure of the report: its file stem, caption, PNG (and SVG), and the title and key that
    name it elsewhere."""
    name: str  # a file stem, unique in the report
    caption: str
    png: bytes
    svg: str | None = None
    title: str = ""  # what a viewer names it (the comparison .rrd's view)
    key: str = ""  # which picture of a batch it is: "v_star_per_test", "figure4", "figure5/<tire>"


def _stem(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _image(name: str, caption: str, fig, *, svg: bool, title: str = "", key: str = "") -> Image:
    svg_text = F.svg_text(_copy_for_svg(fig)) if svg else None
    return Image(name, caption, F.png_bytes(fig), svg_text, title, key)


def _copy_for_svg(fig):
    """A figure is closed once saved; pickling makes an independent copy to save twice."""
    import pickle

    return pickle.loads(pickle.dumps(fig))


def event_images(analysis, *, svg: bool = False) -> dict[int, list[Image]]:
    """Per event index: its drum-and-ring-speed, ring-speed, σ(t) and σ(v) figures."""
    from ..analysis.picture import sigma_of_speed

    out = {}
    name = Path(analysis.recording.path).name
    for ea in analysis.events:
        i = ea.event.index
        stem = _stem(f"{name}_event{i}")
        label = f"{name}, event {i}"
        out[i] = [
            _image(f"{stem}_drum_ring", f"{label}: drum speed and ring speed against time, the event's instants marked",
                   F.drum_ring_figure(ea, analysis.recording.frame, title=f"{label}: drum and ring speed"), svg=svg),
            _image(f"{stem}_ring", f"{label}: ring speed measured and the model alongside",
                   F.ring_figure(ea, analysis.recording.frame, title=f"{label}: ring speed"), svg=svg),
            _image(f"{stem}_sigma_t", f"{label}: growth rate over time, measured and model",
                   F.sigma_t_figure(ea, title=f"{label}: growth rate σ(t)"), svg=svg),
            _image(f"{stem}_sigma_v", f"{label}: growth rate against drum speed with both v*",
                   F.sigma_v_figure(sigma_of_speed(ea), title=f"{label}: σ against drum speed"), svg=svg),
        ]
    return out


def batch_images(frame, curves, planes, *, svg: bool = False) -> list[Image]:
    """The batch's pictures, each drawn once (the HTML report and the comparison .rrd show the same
    bytes): v* per test, Figure 4 (with ``curves``), Figure 5 once per distinct plane."""
    from ..batch_figures import distinct_planes

    out = [_image("v_star_per_test", "v* per test, labelled by file: measured with its 95 % interval, and model",
                  F.v_star_per_test_figure(frame), svg=svg, title="v* per test [m/s], by file", key="v_star_per_test")]
    if curves:
        out.append(_image("figure4_v_star_against_kt", "v* against K_T: each distinct model curve once, the measured "
                          "v* with their 95 % intervals, bounds on v* as arrows", F.figure4(frame, curves), svg=svg,
                          title="Figure 4", key="figure4"))
    for p in distinct_planes(planes):
        names = ", ".join(p.names)
        out.append(_image(_stem(f"figure5_{'_'.join(p.names)}"), f"{names}: the model's v* over K_T × K_ST, every "
                          "event marked with its measured v*; white: no v* (stable at every speed)", F.figure5(p),
                          svg=svg, title=f"Figure 5: {names}", key=f"figure5/{p.tire}"))
    return out


def _img_tag(im: Image) -> str:
    b64 = base64.b64encode(im.png).decode("ascii")
    return (f'<figure id="{html.escape(im.name)}"><img src="data:image/png;base64,{b64}" '
            f'alt="{html.escape(im.caption)}"><figcaption>{html.escape(im.caption)}</figcaption></figure>')


def _cell(v, column: str) -> str:
    from ..batch_table import UNITS
    from .numbers import fixed

    if v is None:
        return "–"
    if isinstance(v, float):
        return fixed(v, UNITS.get(column, ""), signed=column == "v_star_difference_mps")
    return html.escape(str(v))


BOUND_SIGNS = {Status.BELOW: "≤", Status.ABOVE: "≥"}  # what a bound says of v*
LEFT = ("file", "tire", "test_id", "test_start_utc", "status")  # text columns, aligned left
# the summary table sorts by a click on a header (again: the other way) and keeps the rows holding
# the filter's text; numbers sort as numbers (data-v: the full value), a missing one last
TABLE_SCRIPT = """<script>
for (const t of document.querySelectorAll('table.summary')) {
  const body = t.tBodies[0], f = document.getElementById(t.dataset.filter);
  const key = (r, i) => { const c = r.cells[i], v = c.dataset.v;
    return v === undefined ? c.textContent : (v === '' ? null : parseFloat(v)); };
  [...t.tHead.rows[0].cells].forEach((th, i) => th.addEventListener('click', () => {
    const up = th.dataset.dir !== 'up'; th.dataset.dir = up ? 'up' : 'down';
    const rows = [...body.rows].sort((a, b) => { const x = key(a, i), y = key(b, i);
      if (x === null || y === null) return (x === null) - (y === null);
      const c = typeof x === 'number' ? x - y : String(x).localeCompare(String(y)); return up ? c : -c; });
    rows.forEach(r => body.appendChild(r)); }));
  if (f) f.addEventListener('input', () => { const q = f.value.toLowerCase();
    for (const r of body.rows) r.hidden = q !== '' && !r.textContent.toLowerCase().includes(q); });
}
</script>"""


def _sort_value(v) -> str:
    import math

    return "" if v is None or not math.isfinite(float(v)) else repr(float(v))


def summary_table(frame) -> str:
    """The batch's table as HTML: sortable by a click on a header, filtered by the box above it."""
    head = "".join(f'<th class="{"l" if c in LEFT else ""}" title="click to sort">'
                   f'{h if h.startswith(HEADER_HTML) else html.escape(h)}</th>' for c, h in TABLE_COLUMNS)
    rows = []
    for r in rows_of(frame):
        cells = []
        for c, _ in TABLE_COLUMNS:
            v = getattr(r, c)  # (the page's columns: names of the table's)
            v = Path(v).name if c == "file" and v else v
            text = _cell(v, c)
            if c == "v_star_measured_mps" and v is None and r.v_star_measured_bound_mps is not None:
                v = r.v_star_measured_bound_mps  # a bound in its column: "≤ 7.43" (below), "≥ 4.10" (above)
                text = f"{BOUND_SIGNS.get(r.status, '?')} {_cell(v, c)}"
            number = f' data-v="{_sort_value(v)}"' if c not in LEFT else ""
            if c == "status" and v is not None:  # in words; the table's own word on hover
                text, number = html.escape(STATUS_WORDS.get(v, v)), f' title="{html.escape(v)}"'
            cells.append(f'<td class="{"l" if c in LEFT else ""}"{number}>{text}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return ('<p><input id="filter" type="search" placeholder="filter the rows: a tire, a status, a file ..." '
            'size="48"></p>'
            f'<table class="summary" data-filter="filter"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(rows)}</tbody></table>')


def banners(frame) -> str:
    """One banner per log whose rows carry an error, a reading warning (truncated, saturated, ...)
    or a check's finding: above the table, so that no reviewer reads a cut log's numbers unwarned."""
    out, seen = [], set()
    for r in rows_of(frame):
        said = [v for v in (r.error, r.warnings, r.checks) if v]
        if not said or r.file in seen:
            continue
        seen.add(r.file)
        kind = "error" if r.error else "warning"
        out.append(f"<div class='banner {kind}'><b>{html.escape(Path(r.file).name)}</b>: "
                   + "; ".join(html.escape(str(v)) for v in said) + "</div>")
    return "".join(out)


def document(*, title: str, frame, logs=(), batch_figures=()) -> str:
    """``logs``: (Analysis, its event_images) per analyzed log, in order."""
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    parts.append(f"<h2>Summary</h2><p>{frame['file'].n_unique()} log(s), {frame.height} row(s).</p>"
                 + banners(frame) + summary_table(frame))
    if batch_figures:
        parts.append("<h2>Across the tests</h2>" + "".join(_img_tag(im) for im in batch_figures))
    for a, images in logs:
        name = Path(a.recording.path).name
        parts.append(f"<h2>{html.escape(name)}</h2><p>{html.escape(a.tire.name)} on {html.escape(a.rig.name)}, "
                     f"{a.recording.duration_s:.2f} s, {len(a.events)} braking event(s)</p>")
        warned = a.summary().warnings
        if warned:
            parts.append(f"<h3>Warnings ({len(warned)})</h3><ul class='warnings'>" + "".join(
                f"<li><b>{html.escape(w.code)}</b>: {html.escape(w.message)}</li>" for w in warned) + "</ul>")
        parts.extend(f"<p class='note'>{html.escape(note)}</p>" for note in a.notes)
        for ea in a.events:
            s = ea.summary()
            parts.append(f"<h3>event {ea.event.index}: lock at {s.v_lock_mps:.2f} m/s — v* measured "
                         f"{html.escape(measured_text(s))}, model {html.escape(model_text(s))}</h3>")
            parts.extend(_img_tag(im) for im in images.get(ea.event.index, []))
    parts.append("<p class='note'>rigreplay report; images drawn with matplotlib (Agg), embedded as PNG.</p>"
                 + TABLE_SCRIPT + "</body></html>")
    return "\n".join(parts)


def write_report(path: Path, html_text: str, images: list[Image], *, png_dir: Path | None = None,
                 svg_dir: Path | None = None) -> None:
    """Write the report's HTML to ``path`` (atomically) and, when asked, its images as PNG
    files into ``png_dir`` and SVG into ``svg_dir``."""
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


# a v* column of the batch's per-tire summary: (value, 95 % low, 95 % high) columns
SUMMARY_COLUMNS = {"measured": ("v_star_measured_mps", "v_star_measured_ci_low_mps", "v_star_measured_ci_high_mps"),
                   "model": ("v_star_model_mps", "v_star_model_ci_low_mps", "v_star_model_ci_high_mps")}


def summary_value(frame, kind: str) -> str:
    """One tire's v* over its events (``kind``: "measured", "model" or "difference", measured -
    model), to 0.01 m/s: the mean, the span of the events' 95 % intervals and n ("4.70 (4.56..4.82,
    n 6)"; one event: "8.82 (8.54..9.11)"; near-identical
    logs have a spread near 0, which is no uncertainty); "-" when none has one."""
    import polars as pl

    from .numbers import fixed

    col, low, high = SUMMARY_COLUMNS["measured" if kind == "difference" else kind]
    t = frame.filter(pl.col(col).is_not_null() & (pl.col("v_star_model_mps").is_not_null() if kind == "difference"
                                                   else pl.lit(True)))
    if t.is_empty():
        return "-"
    value, lo, hi = t[col], t[low].fill_null(t[col]), t[high].fill_null(t[col])
    if kind == "difference":  # the measured interval less the model's v*
        value, lo, hi = t["v_star_difference_mps"].fill_null(t[col] - t["v_star_model_mps"]), \
            lo - t["v_star_model_mps"], hi - t["v_star_model_mps"]
    sign = kind == "difference"
    span = f"{fixed(float(lo.min()), 'm/s', signed=sign)}..{fixed(float(hi.max()), 'm/s', signed=sign)}"
    if t.height == 1:
        return f"{fixed(float(value[0]), 'm/s', signed=sign)} ({span})"
    return f"{fixed(float(value.mean()), 'm/s', signed=sign)} ({span}, n {t.height})"
