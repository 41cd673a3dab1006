"""Static figures of analysis data objects, drawn with matplotlib headless (Agg).

Reproducible: fixed sizes (``SIZE_IN`` at ``DPI``), fonts and colours; PNGs without a
software/date stamp; SVGs with a fixed hash salt. Each builder takes data already computed
(analysis objects, the batch's summary frame and its figure data) and only draws; every line
carries a ``label`` ("measured", "model", ...) that tests use to read the data back.
"""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")  # headless: before pyplot is imported anywhere in this process
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

SIZE_IN = (8.0, 3.2)  # 800 x 320 px at DPI
PLANE_SIZE_IN = (8.0, 4.8)
DPI = 100
MEASURED, MODEL, BAND, ZERO = "#1f77b4", "#d62728", "#9ecae1", "#555555"
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
RC = {"font.family": "DejaVu Sans", "font.size": 9.0, "axes.titlesize": 10.0, "axes.grid": True,
      "grid.alpha": 0.3, "legend.fontsize": 8.0, "legend.framealpha": 0.85, "svg.hashsalt": "rigreplay",
      "figure.dpi": DPI, "savefig.dpi": DPI}


def _figure(size=SIZE_IN):
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=size, dpi=DPI, layout="constrained")
    return fig, ax


def png_bytes(fig) -> bytes:
    buf = io.BytesIO()
    with plt.rc_context(RC):
        fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def svg_text(fig) -> str:
    buf = io.StringIO()
    with plt.rc_context(RC):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    return buf.getvalue()


def _finite(x) -> np.ndarray:
    return np.asarray(x, float)


def ring_figure(ea, frame, *, title: str):
    """The measured ring speed over the event beside the model alongside's prediction."""
    with plt.rc_context(RC):
        fig, ax = _figure()
        t = frame["t_s"].to_numpy()[ea.event.i_lock:ea.event.i_end]
        ring = frame["ring_speed_radps"].to_numpy()[ea.event.i_lock:ea.event.i_end]
        t0 = float(ea.event.t_lock_s)
        ax.plot(t - t0, ring, color=MEASURED, lw=0.6, label="measured")
        ax.plot(ea.model.t_s - t0, ea.model.ring_speed_radps, color=MODEL, lw=0.6, alpha=0.8, label="model")
        ax.set_xlabel("time after lock [s]")
        ax.set_ylabel("ring speed [rad/s]")
        ax.set_title(title)
        ax.legend(loc="upper right")
    return fig


def sigma_t_figure(ea, *, title: str):
    """The growth rate over time: fitted to the measurement (with its 2-se band) and the model's."""
    with plt.rc_context(RC):
        fig, ax = _figure()
        g, m, t0 = ea.growth, ea.model, float(ea.event.t_lock_s)
        if g.t_s.size:
            ax.fill_between(g.t_s - t0, g.sigma_per_s - 2 * g.sigma_se_per_s, g.sigma_per_s + 2 * g.sigma_se_per_s,
                            color=BAND, alpha=0.6, lw=0, label="measured, 2 se")
            ax.plot(g.t_s - t0, g.sigma_per_s, color=MEASURED, lw=1.4, label="measured")
        ax.plot(m.sigma_t_s - t0, m.sigma_per_s, color=MODEL, lw=1.2, label="model")
        ax.axhline(0.0, color=ZERO, lw=0.8)
        _clip_to(ax, [g.sigma_per_s, m.sigma_per_s])
        ax.set_xlabel("time after lock [s]")
        ax.set_ylabel("growth rate σ [1/s]")
        ax.set_title(title)
        ax.legend(loc="upper left")
    return fig


def _clip_to(ax, series, margin: float = 0.15) -> None:
    """y range over the finite values of ``series`` (a band's outliers do not squash the plot)."""
    vals = np.concatenate([_finite(s)[np.isfinite(_finite(s))] for s in series if np.size(s)] or [np.zeros(1)])
    if vals.size:
        lo, hi = float(min(vals.min(), 0.0)), float(max(vals.max(), 0.0))
        pad = margin * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def sigma_v_figure(pic, *, title: str):
    """σ against drum speed (``analysis.picture.SigmaOfSpeed``): the model's σ(v), the measured
    fit with its band, σ = 0, and both v* as large markers (the measured one with its interval)."""
    with plt.rc_context(RC):
        fig, ax = _figure()
        ax.plot(pic.v_mps, pic.sigma_model_per_s, color=MODEL, lw=1.2, label="σ model")
        if pic.v_fit_mps.size:
            ax.fill_between(pic.v_fit_mps, pic.sigma_fit_per_s - 2 * pic.sigma_fit_se_per_s,
                            pic.sigma_fit_per_s + 2 * pic.sigma_fit_se_per_s, color=BAND, alpha=0.6, lw=0,
                            label="σ measured, 2 se")
            ax.plot(pic.v_fit_mps, pic.sigma_fit_per_s, color=MEASURED, lw=1.6, label="σ measured")
        ax.axhline(0.0, color=ZERO, lw=0.8)
        if pic.v_star_model_mps is not None:
            ax.plot([pic.v_star_model_mps], [0.0], "D", ms=11, mfc="white", mec=MODEL, mew=2.2, ls="none",
                    label=f"v* model {pic.v_star_model_mps:.2f} m/s")
        if pic.v_star_measured_mps is not None:
            lo, hi = pic.v_star_measured_ci_mps or (pic.v_star_measured_mps,) * 2
            ax.errorbar([pic.v_star_measured_mps], [0.0], xerr=[[pic.v_star_measured_mps - lo], [hi - pic.v_star_measured_mps]],
                        fmt="o", ms=10, color=MEASURED, mec="black", capsize=5, lw=2,
                        label=f"v* measured {pic.v_star_measured_mps:.2f} m/s [{lo:.2f}, {hi:.2f}]")
        _clip_to(ax, [pic.sigma_model_per_s, pic.sigma_fit_per_s])
        ax.set_xlim(0.0, pic.v_max_mps)
        ax.set_xlabel("drum speed [m/s]")
        ax.set_ylabel("growth rate σ [1/s]")
        ax.set_title(title)
        ax.legend(loc="upper right")
    return fig


def figure4(frame, curves, *, title: str = "v* against the sidewall stiffness K_T (the paper's Figure 4)"):
    """Each tire's model v*(K_T) and its measured v* (with intervals) at the events' effective K_T;
    no line where the model has no v*, no point where the measurement gives none."""
    import polars as pl

    with plt.rc_context(RC):
        fig, ax = _figure(PLANE_SIZE_IN)
        for i, c in enumerate(curves):
            color = PALETTE[i % len(PALETTE)]
            ax.plot(c.kt_nm_per_rad, c.v_star_mps, color=color, lw=1.4, label=f"{c.tire}: model")
            t = frame.filter((pl.col("tire") == c.tire) & pl.col("v_star_measured_mps").is_not_null()
                             & pl.col("kt_effective_nm_per_rad").is_not_null())
            if t.height:
                v = t["v_star_measured_mps"].to_numpy()
                lo = t["v_star_measured_ci_low_mps"].fill_null(np.nan).to_numpy()
                hi = t["v_star_measured_ci_high_mps"].fill_null(np.nan).to_numpy()
                err = np.nan_to_num(np.vstack([v - lo, hi - v]))
                ax.errorbar(t["kt_effective_nm_per_rad"].to_numpy(), v, yerr=err, fmt="o", ms=6, color=color,
                            mec="black", capsize=3, ls="none", label=f"{c.tire}: measured")
        ax.set_xscale("log")
        ax.set_xlabel("sidewall stiffness K_T [N m/rad]")
        ax.set_ylabel("de-stabilizing speed v* [m/s]")
        ax.set_ylim(bottom=0.0)
        ax.set_title(title)
        ax.legend(loc="upper right", ncols=2 if len(curves) > 3 else 1)
    return fig


def figure5(plane, *, title: str | None = None):
    """The model's v* over K_T x K_ST for one tire (``batch_figures.KtKstPlane``) as a heat map
    with labelled contours; white where there is no v*; the tire's events marked."""
    with plt.rc_context(RC):
        fig, ax = _figure(PLANE_SIZE_IN)
        v = np.ma.masked_invalid(plane.v_star_mps)
        ax.grid(False)
        mesh = ax.pcolormesh(plane.kst_nm_per_rad, plane.kt_nm_per_rad, v, shading="gouraud", cmap="viridis")
        if np.isfinite(plane.v_star_mps).sum() > 4:
            cs = ax.contour(plane.kst_nm_per_rad, plane.kt_nm_per_rad, v, colors="white", linewidths=0.7, levels=8)
            ax.clabel(cs, fmt="%.1f", fontsize=7)
        fig.colorbar(mesh, ax=ax, label="model v* [m/s] (white: none)")
        if plane.marks:
            ax.plot([m.kst_nm_per_rad for m in plane.marks], [m.kt_nm_per_rad for m in plane.marks], "*", ms=14,
                    mfc="white", mec="black", ls="none", label=f"{plane.tire}: events")
            ax.legend(loc="upper right")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("suspension stiffness K_ST [N m/rad]")
        ax.set_ylabel("sidewall stiffness K_T [N m/rad]")
        ax.set_title(title or f"{plane.tire}: v* over K_T × K_ST (the paper's Figure 5)")
    return fig


# axis labels of parameters the sweeps use most; any other parameter's name carries its unit
AXIS_LABELS = {"kt_nm_per_rad": "sidewall stiffness K_T [N m/rad]", "kst_nm_per_rad": "suspension stiffness K_ST [N m/rad]",
               "ct_nms_per_rad": "sidewall damping C_T [N m s/rad]", "cst_nms_per_rad": "suspension damping C_ST [N m s/rad]",
               "normal_load_n": "normal load F_z [N]", "drum_mass_kg": "drum mass M [kg]"}


def _axis(ax, which: str, name: str, values) -> None:
    getattr(ax, f"set_{which}label")(AXIS_LABELS.get(name, name))
    v = np.asarray(values, float)
    if v.size > 1 and v.min() > 0 and v.max() / v.min() > 10:
        getattr(ax, f"set_{which}scale")("log")


def sweep_figure(s, *, title: str):
    """A ``models.Sweep`` of one axis (v* against it) or two (a heat map with contours, the first
    axis up, white where there is no v*)."""
    if len(s.names) == 1:
        with plt.rc_context(RC):
            fig, ax = _figure()
            ax.plot(s.values[0], s.v_star_mps, "o-", color=MODEL, ms=3, lw=1.2, label="v* model")
            _axis(ax, "x", s.names[0], s.values[0])
            ax.set_ylabel("de-stabilizing speed v* [m/s]")
            ax.set_ylim(bottom=0.0)
            ax.set_title(title)
            ax.legend(loc="upper right")
        return fig
    if len(s.names) != 2:
        from ...models.errors import ArgumentError

        raise ArgumentError("sweep", "a picture of a sweep needs one or two swept axes")
    with plt.rc_context(RC):
        fig, ax = _figure(PLANE_SIZE_IN)
        ax.grid(False)
        v = np.ma.masked_invalid(s.v_star_mps)
        mesh = ax.pcolormesh(s.values[1], s.values[0], v, shading="gouraud", cmap="viridis")
        if np.isfinite(s.v_star_mps).sum() > 4 and min(s.v_star_mps.shape) > 1:
            cs = ax.contour(s.values[1], s.values[0], v, colors="white", linewidths=0.7, levels=8)
            ax.clabel(cs, fmt="%.1f", fontsize=7)
        fig.colorbar(mesh, ax=ax, label="model v* [m/s] (white: none)")
        _axis(ax, "x", s.names[1], s.values[1])
        _axis(ax, "y", s.names[0], s.values[0])
        ax.set_title(title)
    return fig


def growth_figure(v_mps, sigma_per_s, crossings, *, title: str):
    """The model's sigma(v) with every sigma = 0 crossing marked (destabilizing: filled)."""
    with plt.rc_context(RC):
        fig, ax = _figure()
        ax.plot(v_mps, sigma_per_s, color=MODEL, lw=1.2, label="σ model")
        ax.axhline(0.0, color=ZERO, lw=0.8)
        for v, destab in crossings:
            ax.plot([v], [0.0], "D", ms=10, mfc=MODEL if destab else "white", mec=MODEL, mew=2, ls="none",
                    label=f"{'v*' if destab else 're-stabilizing'} {v:.2f} m/s")
        _clip_to(ax, [sigma_per_s])
        ax.set_xlabel("drum speed [m/s]")
        ax.set_ylabel("growth rate σ [1/s]")
        ax.set_title(title)
        ax.legend(loc="upper right")
    return fig


def v_star_per_test_figure(frame, *, title: str = "v* per test: measured (95 % interval) and model"):
    """One row per braking event, labelled by file and event: measured v* with its interval,
    the model's v* as a diamond; nothing where there is none. 800 px wide, 26 px per row."""
    import polars as pl

    rows = frame.filter(pl.col("event").is_not_null()).sort(["tire", "file", "event"])
    n = max(rows.height, 1)
    with plt.rc_context(RC):
        fig, ax = _figure((8.0, 1.4 + 0.26 * n))
        labels = [f"{r['file'].rsplit('/', 1)[-1]} #{r['event']} ({r['tire']})" for r in rows.iter_rows(named=True)]
        y = np.arange(rows.height)[::-1].astype(float)
        tires = sorted(rows["tire"].unique().to_list()) if rows.height else []
        for i, tire in enumerate(tires):
            color = PALETTE[i % len(PALETTE)]
            m = (rows["tire"] == tire).to_numpy()
            meas = rows["v_star_measured_mps"].cast(pl.Float64).fill_null(np.nan).to_numpy()[m]
            lo = rows["v_star_measured_ci_low_mps"].cast(pl.Float64).fill_null(np.nan).to_numpy()[m]
            hi = rows["v_star_measured_ci_high_mps"].cast(pl.Float64).fill_null(np.nan).to_numpy()[m]
            model = rows["v_star_model_mps"].cast(pl.Float64).fill_null(np.nan).to_numpy()[m]
            has = np.isfinite(meas)
            if has.any():
                ax.errorbar(meas[has], y[m][has], xerr=np.nan_to_num(np.vstack([meas - lo, hi - meas])[:, has]),
                            fmt="o", ms=7, color=color, mec="black", capsize=3, ls="none", label=f"{tire}: measured")
            has = np.isfinite(model)
            if has.any():
                ax.plot(model[has], y[m][has], "D", ms=7, mfc="white", mec=color, mew=1.8, ls="none",
                        label=f"{tire}: model")
        ax.set_yticks(y, labels)
        ax.set_ylim(-0.7, rows.height - 0.3)
        ax.set_xlabel("de-stabilizing speed v* [m/s]")
        ax.set_xlim(left=0.0)
        ax.set_title(title)
        if tires:  # outside, to the right: a legend over the points would hide some
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig
