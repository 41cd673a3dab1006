"""Static figures of analysis data objects, drawn with matplotlib headless (Agg).

Reproducible: fixed sizes (``SIZE_IN`` at ``DPI``, PNGs saved at ``SAVE_DPI``: twice the
density, 2000 px wide, for a laptop's screen), fonts and colours; PNGs without a software/date
stamp; SVGs with a fixed hash salt. Each builder takes data already computed
(analysis objects, the batch's summary frame and its figure data) and only draws; every line
carries a ``label`` ("measured", "model", ...) that tests use to read the data back.
"""
from __future__ import annotations

from .canvas import (DPI, PLANE_SIZE_IN, RC, SIZE_IN, fix_margins, new_figure,  # noqa: F401 -- first: it
                     plain_log_ticks, png_bytes, svg_text)  # selects Agg; png_bytes and svg_text re-exported

import matplotlib  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.result import Status  # noqa: E402

MEASURED, MODEL, BAND, ZERO = "#1f77b4", "#d62728", "#9ecae1", "#555555"
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
MARKS = {"brake": ("#e377c2", "brake"), "lock": ("#bcbd22", "lock"), "rest": ("#7f7f7f", "hub at rest"),
         "stop": ("#9467bd", "drum stop")}
AFTER_LOCK = ("lock", "rest", "stop")  # the instants a plot from the lock on marks
CHAR_IN = 0.075  # a character of a 9-10 pt DejaVu Sans label, about (a margin for a text of known length)


def _finite(x) -> np.ndarray:
    return np.asarray(x, float)


def _marks(ax, ev, t0: float = 0.0, *, label: bool = False, kinds=tuple(MARKS)) -> None:
    """The event's brake / lock / rest / stop (those of ``kinds``) as dashed vertical lines
    (``picture.event_marks``)."""
    from ..analysis.picture import event_marks

    for m in (m for m in event_marks(ev) if m.kind in kinds):
        color, name = MARKS[m.kind]
        ax.axvline(m.t_s - t0, color=color, lw=1.0, ls="--", zorder=1, label=name if label else None)


def ring_figure(ea, frame, *, title: str):
    """The measured ring speed over the event beside the model alongside's prediction: the model
    a wide pale line beneath, the measurement thin on top."""
    with plt.rc_context(RC):
        fig, ax = new_figure()
        t = frame["t_s"].to_numpy()[ea.event.i_lock:ea.event.i_end]
        ring = frame["ring_speed_radps"].to_numpy()[ea.event.i_lock:ea.event.i_end]
        t0 = float(ea.event.t_lock_s)
        ax.plot(ea.model.t_s - t0, ea.model.ring_speed_radps, color=MODEL, lw=2.2, alpha=0.45, label="model",
                zorder=2)
        ax.plot(t - t0, ring, color=MEASURED, lw=0.7, label="measured", zorder=3)
        _marks(ax, ea.event, t0, kinds=AFTER_LOCK)
        ax.set_xlabel("time after lock [s] (dashed: lock, hub at rest, drum stop)")
        ax.set_ylabel("ring speed [rad/s]")
        ax.set_title(title)
        ax.legend(loc="upper right")
    return fig


def drum_ring_figure(ea, frame, *, title: str):
    """The drum speed and the ring speed against log time over the whole event, from before the
    brake to after the stop, on two axes sharing time; the event's instants marked."""
    ev = ea.event
    t = frame["t_s"].to_numpy()
    lo = (ev.t_brake_s if ev.t_brake_s is not None else ev.t_lock_s) - 0.5
    hi = (ev.t_stop_s if ev.t_stop_s is not None else float(t[-1])) + 0.3
    m = (t >= lo) & (t <= hi)
    with plt.rc_context(RC):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=SIZE_IN, dpi=DPI, sharex=True)
        fix_margins(fig, (0.85, 1.6, 0.55, 0.4), hspace=0.12)  # the legends outside, right: "hub at rest" and a line
        a1.plot(t[m], frame["dyno_speed_mps"].to_numpy()[m], color="#2ca02c", lw=1.2, label="drum speed")
        a2.plot(t[m], frame["ring_speed_radps"].to_numpy()[m], color=MEASURED, lw=0.7, label="ring speed")
        for ax in (a1, a2):
            _marks(ax, ev, label=ax is a1)
        a1.set_ylabel("drum [m/s]")
        a2.set_ylabel("ring [rad/s]")
        a2.set_xlabel("log time [s]")
        a1.set_title(title)
        a1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        a2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def sigma_t_figure(ea, *, title: str):
    """The growth rate over time: fitted to the measurement (with its 2-se band) and the model's."""
    with plt.rc_context(RC):
        fig, ax = new_figure()
        g, m, t0 = ea.growth, ea.model, float(ea.event.t_lock_s)
        if g.t_s.size:
            ax.fill_between(g.t_s - t0, g.sigma_per_s - 2 * g.sigma_se_per_s, g.sigma_per_s + 2 * g.sigma_se_per_s,
                            color=BAND, alpha=0.6, lw=0, label="measured, 2 se")
            ax.plot(g.t_s - t0, g.sigma_per_s, color=MEASURED, lw=1.4, label="measured", zorder=3)
        ax.plot(m.sigma_t_s - t0, m.sigma_per_s, color=MODEL, lw=2.2, alpha=0.45, label="model", zorder=2)
        ax.axhline(0.0, color=ZERO, lw=0.8)
        _marks(ax, ea.event, t0, kinds=AFTER_LOCK)
        _clip_to(ax, [g.sigma_per_s, m.sigma_per_s])
        ax.set_xlabel("time after lock [s] (dashed: lock, hub at rest, drum stop)")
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
    fit with its band, σ = 0, and both v* as pins standing on σ = 0 at v* (the model's head above
    the axis, the measured one's below with its interval), so that close values stay apart."""
    with plt.rc_context(RC):
        fig, ax = new_figure()
        ax.plot(pic.v_mps, pic.sigma_model_per_s, color=MODEL, lw=1.2, label="σ model")
        if pic.v_fit_mps.size:
            ax.fill_between(pic.v_fit_mps, pic.sigma_fit_per_s - 2 * pic.sigma_fit_se_per_s,
                            pic.sigma_fit_per_s + 2 * pic.sigma_fit_se_per_s, color=BAND, alpha=0.6, lw=0,
                            label="σ measured, 2 se")
            ax.plot(pic.v_fit_mps, pic.sigma_fit_per_s, color=MEASURED, lw=1.6, label="σ measured")
        ax.axhline(0.0, color=ZERO, lw=0.8)
        _clip_to(ax, [pic.sigma_model_per_s, pic.sigma_fit_per_s])
        head = 0.14 * float(np.diff(ax.get_ylim())[0])
        if pic.v_star_model_mps is not None:
            ax.plot([pic.v_star_model_mps] * 2, [0.0, head], color=MODEL, lw=1.2)
            ax.plot([pic.v_star_model_mps], [head], "D", ms=9, mfc="white", mec=MODEL, mew=2.0, ls="none",
                    label=f"v* model {pic.v_star_model_mps:.2f} m/s")
        if pic.v_star_measured_mps is not None:
            v = pic.v_star_measured_mps
            lo, hi = pic.v_star_measured_ci_mps or (v, v)
            ax.plot([v] * 2, [0.0, -head], color=MEASURED, lw=1.2)
            ax.errorbar([v], [-head], xerr=[[v - lo], [hi - v]], fmt="o", ms=8, color=MEASURED, mec="black",
                        capsize=5, lw=2, label=f"v* measured {v:.2f} m/s [{lo:.2f}, {hi:.2f}]")
        ax.set_xlim(0.0, pic.v_max_mps)
        ax.set_xlabel("drum speed [m/s]")
        ax.set_ylabel("growth rate σ [1/s]")
        ax.set_title(title)
        ax.legend(loc="upper right")
    return fig


def _bound(ax, p, color) -> None:
    """A bound on v* (``batch_figures.Figure4Point`` without a value): a bar at the bound and an
    arrow the way v* lies (up: above; down: below, stable above the floor)."""
    step = 0.9 if p.status == Status.ABOVE else -min(0.9, 0.8 * p.bound_mps)
    ax.plot([p.kt_nm_per_rad], [p.bound_mps], "_", ms=14, mew=2.2, color=color, ls="none", zorder=4)
    ax.annotate("", xy=(p.kt_nm_per_rad, p.bound_mps + step), xytext=(p.kt_nm_per_rad, p.bound_mps),
                arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.8, "shrinkA": 0, "shrinkB": 0}, zorder=4)


def figure4(frame, curves, *, title: str = "v* against the sidewall stiffness K_T (the paper's Figure 4)"):
    """Each distinct model curve v*(K_T) once (its legend names the tires that share it), every
    measured v* with its 95 % interval at the event's effective K_T, and the events whose status
    bounds v* (above, below, stable above the floor) as arrows from the bound; no line where the
    model has no v*. The legend outside the axes, never over the data."""
    from ..batch_figures import BOUND_STATUSES, distinct_curves, figure4_points

    tires = sorted({c.tire for c in curves} | set(frame["tire"].drop_nulls().unique().to_list()))
    color = {t: PALETTE[i % len(PALETTE)] for i, t in enumerate(tires)}
    points = figure4_points(frame)
    with plt.rc_context(RC):
        fig, ax = new_figure(PLANE_SIZE_IN)
        for c in distinct_curves(curves):
            ax.plot(c.kt_nm_per_rad, c.v_star_mps, color=color[c.tire], lw=1.6, zorder=2,
                    label=f"model: {', '.join(c.names)}")
        for tire in tires:
            pts = [p for p in points if p.tire == tire]
            meas = [p for p in pts if p.v_star_mps is not None]
            if meas:
                v = np.array([p.v_star_mps for p in meas])
                ci = np.array([p.ci_mps or (p.v_star_mps, p.v_star_mps) for p in meas], float)
                ax.errorbar([p.kt_nm_per_rad for p in meas], v, yerr=np.vstack([v - ci[:, 0], ci[:, 1] - v]),
                            fmt="o", ms=4, color=color[tire], mec="black", mew=0.6, elinewidth=1.8, capsize=7,
                            capthick=1.8, ls="none", zorder=5, label=f"{tire}: measured, 95 %")
            for i, p in enumerate(q for q in pts if q.v_star_mps is None):
                _bound(ax, p, color[tire])
                if i == 0:
                    ax.plot([], [], "_", ms=14, mew=2.2, color=color[tire],
                            label=f"{tire}: v* {BOUND_STATUSES[p.status]} {p.bound_mps:.2f} m/s "
                                  f"({p.status.replace('_', ' ')})")
        ax.set_xscale("log")
        ax.set_xticks([2e3, 5e3, 1e4, 2e4, 5e4], ["2 000", "5 000", "10 000", "20 000", "50 000"])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("sidewall stiffness K_T [N m/rad]")
        ax.set_ylabel("de-stabilizing speed v* [m/s]")
        ax.set_ylim(bottom=0.0)
        ax.set_title(title)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        longest = max(map(len, ax.get_legend_handles_labels()[1]), default=0)
        fix_margins(fig, (0.85, 0.45 + CHAR_IN * longest, 0.55, 0.4))  # the legend's width, outside right
    return fig


def figure5(plane, *, title: str | None = None):
    """The model's v* over K_T x K_ST (``batch_figures.KtKstPlane``, once per distinct plane) as a
    heat map with labelled contours, every tire's events marked with their measured v*, and in
    words what white means."""
    names = ", ".join(plane.names)
    tires = list(dict.fromkeys(m.tire or plane.tire for m in plane.marks))
    with plt.rc_context(RC):
        rows = -(-len(tires) // 4) if plane.marks else 0  # the legend's rows, below the plot
        fig, ax = new_figure(PLANE_SIZE_IN, margins=(0.85, 0.2, 0.6 + (0.3 + 0.22 * rows if rows else 0.0), 0.6))
        v = np.ma.masked_invalid(plane.v_star_mps)
        ax.grid(False)
        mesh = ax.pcolormesh(plane.kst_nm_per_rad, plane.kt_nm_per_rad, v, shading="gouraud", cmap="viridis")
        if np.isfinite(plane.v_star_mps).sum() > 4:
            cs = ax.contour(plane.kst_nm_per_rad, plane.kt_nm_per_rad, v, colors="white", linewidths=0.8, levels=8)
            ax.clabel(cs, fmt="%.1f m/s", fontsize=9, inline_spacing=8)
        fig.colorbar(mesh, ax=ax, label="model v* [m/s]")
        for i, tire in enumerate(tires):
            ms = [m for m in plane.marks if (m.tire or plane.tire) == tire]
            ax.plot([m.kst_nm_per_rad for m in ms], [m.kt_nm_per_rad for m in ms], "*", ms=15,
                    mfc=PALETTE[i % len(PALETTE)], mec="white", mew=1.2, ls="none", label=f"{tire}: events")
            at: dict[tuple, list[float]] = {}  # events at one place: one label with every value
            for m in ms:
                if m.v_star_measured_mps is not None:
                    at.setdefault((m.kst_nm_per_rad, round(m.kt_nm_per_rad, -1)), []).append(m.v_star_measured_mps)
            for (kst, kt), vs in at.items():
                ax.annotate(", ".join(dict.fromkeys(f"{x:.2f}" for x in sorted(vs))) + " m/s", (kst, kt),
                            xytext=(10, -4), textcoords="offset points", color="white", fontsize=9,
                            bbox={"boxstyle": "round,pad=0.2", "fc": "black", "alpha": 0.55, "lw": 0})
        if plane.marks:  # below the plot: over it, it would hide part of the plane
            fig.legend(loc="lower center", ncols=min(4, len(tires)), title="events, their measured v* beside")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers: a log axis' 10^n labels are mathtext, a quarter
            plain_log_ticks(axis)         # of this figure's time to parse
        ax.set_xlabel("suspension stiffness K_ST [N m/rad]")
        ax.set_ylabel("sidewall stiffness K_T [N m/rad]")
        white = "white: no v*, the model is stable at every speed" if np.isnan(plane.v_star_mps).any() \
            else "no white here: every point has a v* (white would be: stable at every speed)"
        ax.set_title((title or f"{names}: v* over K_T × K_ST (the paper's Figure 5)") + "\n" + white)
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
            fig, ax = new_figure()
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
        fig, ax = new_figure(PLANE_SIZE_IN, layout="constrained")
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
        fig, ax = new_figure()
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
    the model's v* as a diamond; nothing where there is none. 1000 px wide (at DPI), 30 px per row."""
    import polars as pl

    rows = frame.filter(pl.col("event").is_not_null()).sort(["tire", "file", "event"])
    n = max(rows.height, 1)
    with plt.rc_context(RC):
        labels = [f"{r['file'].rsplit('/', 1)[-1]} #{r['event']} ({r['tire']})" for r in rows.iter_rows(named=True)]
        widest = max((len(t) for t in rows["tire"].unique().to_list()), default=0) + len(": measured")
        # the margins from the text's length (DejaVu Sans at 10 pt: under 0.08 in a character)
        fig, ax = new_figure((SIZE_IN[0], 1.6 + 0.3 * n), margins=(
            0.3 + 0.08 * max(map(len, labels), default=4), 0.9 + 0.07 * widest, 0.55, 0.4))
        y = np.arange(rows.height)[::-1].astype(float)
        tires = sorted(rows["tire"].unique().to_list()) if rows.height else []
        tops = []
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
            bound = rows["v_star_measured_bound_mps"].cast(pl.Float64).fill_null(np.nan).to_numpy()[m]
            status = rows["status"].to_numpy()[m]
            for b, yy, st in zip(bound, y[m], status, strict=True):  # a bound: an arrow towards where v* is
                if np.isfinite(b) and st in (Status.ABOVE, Status.BELOW):
                    ax.annotate("", xy=(b + (0.6 if st == Status.ABOVE else -0.6), yy), xytext=(b, yy),
                                arrowprops=dict(arrowstyle="->", color=color, lw=1.8))
            tops.append(np.r_[meas, hi, model, bound + 0.6])
        ax.set_yticks(y, labels)
        ax.set_ylim(-0.7, rows.height - 0.3)
        ax.set_xlabel("de-stabilizing speed v* [m/s]")
        top = np.concatenate(tops) if tops else np.zeros(0)
        top = top[np.isfinite(top)]
        ax.set_xlim(0.0, 1.08 * float(top.max()) + 0.2 if top.size else 10.0)  # nothing at the frame
        ax.set_title(title)
        if tires:  # outside, to the right: a legend over the points would hide some
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig
