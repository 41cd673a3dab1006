"""An event's answer in words, where the viewer shows it first: the event tab's name (``event 0 ·
v* 4.70 m/s``) and a line above its plots - v* measured with its 95 % interval or what the data show
instead, the model's v* beside it (never called measured), and the log's warnings (the first one's
gist in the line's title, the first few below it; the summary tab has every one with its evidence)."""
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


GIST_CHARS = 60  # a warning's first words in a view's title
SHOWN = 3  # warnings listed under the verdict line (the rest: the summary tab)


def gist(message: str, chars: int = GIST_CHARS) -> str:
    """A warning's first clause, cut at a word to ``chars`` ("...": there is more in the summary tab)."""
    first = message.split(";")[0]
    prefix, sep, rest = first.partition(": ")  # "<file>: <what>": the what
    head = rest if sep and len(prefix) < 80 else first
    return head if len(head) <= chars else head[:chars].rsplit(" ", 1)[0] + " ..."


def headline(e: EventResult, *, warnings: tuple[str, ...] = ()) -> str:
    """The answer short enough for a view's title (shown even where the view is too small for
    text): with the first warning's gist, so a cut log is said where its numbers are."""
    model = "none" if e.v_star_model_mps is None else f"{e.v_star_model_mps:.2f} m/s"
    out = f"v* measured: {measured_text(e)} · model: {model}"
    if not warnings:
        return out
    more = f" (+{len(warnings) - 1} more, summary tab)" if len(warnings) > 1 else ""
    return out + f" · ⚠ {gist(warnings[0])}{more}"


def verdict_markdown(e: EventResult, *, warnings: tuple[str, ...] = ()) -> str:
    """**v* measured** (interval or status in words) · the model's v*; below, each warning (the
    first ``SHOWN``; the summary tab has them all, with their evidence)."""
    line = f"**v\\* measured: {measured_text(e)}** ({str(e.v_star_measured_status).replace('_', ' ')})"
    line += f" · v\\* of the model: {model_text(e)}"
    if e.v_star_model_fitted_mps is not None:
        line += f" · the model refitted to this event: {e.v_star_model_fitted_mps:.2f} m/s (the model's, not measured)"
    lines = [line] + [f"- ⚠ {w}" for w in warnings[:SHOWN]]
    if len(warnings) > SHOWN:
        lines.append(f"- and {len(warnings) - SHOWN} more: see the summary tab")
    return "\n\n".join(lines[:1]) + ("\n\n" + "\n".join(lines[1:]) if len(lines) > 1 else "")
