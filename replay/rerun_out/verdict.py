"""An event's answer in words, where the viewer shows it first: the event tab's name (``event 0 ·
v* 4.70 m/s``) and a line above its plots - v* measured with its 95 % interval or what the data show
instead, the model's v* beside it (never called measured), and how many warnings the summary tab
lists (issue #38, item 2)."""
from __future__ import annotations

from ..analysis.result import EventResult, Status, measured_text, model_text

# the tab's short word for each status (a tab's name is a few words wide)
SHORT = {Status.MEASURED: "v* {v:.2f} m/s", Status.ABOVE: "v* ≥ {b:.2f}", Status.BELOW: "v* ≤ {b:.2f}",
         Status.STABLE_ABOVE_FLOOR: "stable", Status.NOT_OBSERVABLE: "v* not seen", Status.INCONCLUSIVE: "inconclusive",
         Status.NONLINEAR: "too large"}


def tab_name(e: EventResult) -> str:
    """``event <i> · <the answer in two or three words>``."""
    word = SHORT.get(e.v_star_measured_status, str(e.v_star_measured_status))
    v, b = e.v_star_measured_mps, e.v_star_measured_bound_mps
    if ("{v" in word and v is None) or ("{b" in word and b is None):
        word = word.split(" ", 1)[0] + " " + str(e.v_star_measured_status).replace("_", " ")
    return f"event {e.event} · " + word.format(v=v or 0.0, b=b or 0.0)


def headline(e: EventResult, *, warnings: int = 0) -> str:
    """The answer short enough for a view's title (shown even where the view is too small for text)."""
    model = "none" if e.v_star_model_mps is None else f"{e.v_star_model_mps:.2f} m/s"
    out = f"v* measured: {measured_text(e)} · model: {model}"
    return out + (f" · ⚠ {warnings} warning{'s' if warnings != 1 else ''} (summary tab)" if warnings else "")


def verdict_markdown(e: EventResult, *, warnings: int = 0) -> str:
    """One line: **v* measured** (interval or status in words) · the model's v* · warnings."""
    line = f"**v\\* measured: {measured_text(e)}** ({str(e.v_star_measured_status).replace('_', ' ')})"
    line += f" · v\\* of the model: {model_text(e)}"
    if e.v_star_model_fitted_mps is not None:
        line += f" · the model refitted to this event: {e.v_star_model_fitted_mps:.2f} m/s (the model's, not measured)"
    if warnings:
        line += f" · ⚠ {warnings} warning{'s' if warnings != 1 else ''}: see the summary tab"
    return line
