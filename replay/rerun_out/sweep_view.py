"""``bifurcation --rrd``: the picture of a sweep (the matplotlib figure, as an image with its
axes in m/s and N m/rad) beside the raw v* values (a tensor view: hover for a value)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .rrd_file import rrd_file
from .sinks import APPLICATION_ID


def write_sweep_rrd(path: Path, *, png: bytes, title: str, names: tuple[str, ...] = (), values=(),
                    v_star_mps: np.ndarray | None = None) -> None:
    """Writes the sweep's picture ``png`` to the .rrd at ``path``, with a two-axis sweep's v* (m/s) as
    a tensor and the swept axes' values as text."""
    views = [rrb.Spatial2DView(name=title, origin="/bifurcation/figure")]
    if v_star_mps is not None and v_star_mps.ndim == 2:
        views.append(rrb.TensorView(name="v* [m/s] over the grid (rows: first axis)", origin="/bifurcation/v_star_mps"))
    bp = rrb.Blueprint(rrb.Horizontal(*views, column_shares=[3, 2][: len(views)]), rrb.TimePanel(state="collapsed"),
                       collapse_panels=True)
    with rrd_file(path, rr.RecordingStream(APPLICATION_ID, recording_id="rigreplay-bifurcation"), blueprint=bp) as s:
        rr.log("/bifurcation/figure", rr.EncodedImage(contents=png, media_type="image/png"), static=True, recording=s)
        if v_star_mps is not None and v_star_mps.ndim == 2:
            finite = v_star_mps[np.isfinite(v_star_mps)]
            rng = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            rr.log("/bifurcation/v_star_mps", rr.Tensor(np.nan_to_num(v_star_mps, nan=0.0), dim_names=list(names),
                                                        value_range=rng), static=True, recording=s)
        if names:
            axes = "\n".join(f"- {n}: {', '.join(f'{x:g}' for x in v)}" for n, v in zip(names, values, strict=True))
            rr.log("/bifurcation/axes", rr.TextDocument(f"# {title}\n\nswept axes:\n\n{axes}\n\nno v*: drawn white "
                                                        "(0 in the tensor)", media_type="text/markdown"),
                   static=True, recording=s)
