"""The canvas every report figure is drawn on, with matplotlib headless (Agg): fixed sizes
(``SIZE_IN`` at ``DPI``, PNGs saved at ``SAVE_DPI``: twice the density, 2000 px wide, for a
laptop's screen), fonts, fixed margins or a layout run once, PNGs without a software/date stamp
(zlib at level 1), SVGs with a fixed hash salt, plain tick labels on log axes."""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")  # headless: before pyplot is imported anywhere in this process
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

SIZE_IN = (10.0, 4.0)  # 1000 x 400 px at DPI, the PNG 2000 x 800 (SAVE_DPI)
PLANE_SIZE_IN = (10.0, 6.0)
DPI = 100
SAVE_DPI = 200
RC = {"font.family": "DejaVu Sans", "font.size": 10.0, "axes.titlesize": 11.0, "axes.grid": True,
      "grid.alpha": 0.3, "legend.fontsize": 9.0, "legend.framealpha": 0.85, "svg.hashsalt": "rigreplay",
      "figure.dpi": DPI, "savefig.dpi": SAVE_DPI}
# margins in inches (left, right, bottom, top) of a figure whose text is known in advance: ticks of a
# few digits and a unit label on each axis, a title, legends inside or of known width outside. Fixed
# margins cost nothing; a layout engine lays the figure out by measuring every text (a third of a
# report's drawing). Figures whose text varies (Figure 4's legend, Figure 5's colour bar) keep one.
MARGINS_IN = (0.85, 0.2, 0.55, 0.4)


def fix_margins(fig, margins=MARGINS_IN, **space) -> None:
    """Sets ``fig``'s margins (left, right, bottom, top) to ``margins`` in inches, whatever its size."""
    (w, h), (left, right, bottom, top) = fig.get_size_inches(), margins
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, **space)


def new_figure(size=SIZE_IN, *, margins=MARGINS_IN, layout: str | None = None):
    """A figure and its axes at ``size`` (inches): fixed ``margins`` (inches), or a ``layout`` engine."""
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=size, dpi=DPI, layout=layout)
        if layout is None:
            fix_margins(fig, margins)
    return fig, ax


def _laid_out(fig) -> None:
    """The figure's layout computed once and fixed: with a layout engine, savefig first draws the
    whole figure without rendering to lay it out, then again to render (measured: 8 draws for a
    log's 4 figures, the first 4 a third of the report's drawing)."""
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
        fig.set_layout_engine(None)  # (not "none": a placeholder engine, which savefig lays out again)


def png_bytes(fig) -> bytes:
    """``fig`` as PNG bytes at ``SAVE_DPI`` (laid out once, no software stamp); the figure is closed."""
    buf = io.BytesIO()
    with plt.rc_context(RC):
        _laid_out(fig)
        # zlib at level 1: at its default 6, encoding was 40 % of a figure's time (the files ~1.2x larger)
        fig.savefig(buf, format="png", dpi=SAVE_DPI, metadata={"Software": None}, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return buf.getvalue()


def svg_text(fig) -> str:
    """``fig`` as SVG text (no date or creator stamp); the figure is closed."""
    buf = io.StringIO()
    with plt.rc_context(RC):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    return buf.getvalue()


def plain_log_ticks(axis) -> None:
    """Ticks of a log axis at 1, 2 and 5 per decade within its limits, written as plain numbers."""
    lo, hi = sorted(axis.get_view_interval())
    ticks = [m * 10.0 ** e for e in range(int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi))) + 1)
             for m in (1, 2, 5) if lo <= m * 10.0 ** e <= hi]
    axis.set_ticks(ticks, [f"{t:,.0f}".replace(",", " ") if t >= 1 else f"{t:g}" for t in ticks])
    axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
