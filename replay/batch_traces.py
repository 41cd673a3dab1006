"""What a batch keeps of each event's time series, for the comparison's overlays: the measured
ring speed over the locked phase (from where the model alongside starts, a settling time after
the hub came to rest, to the end of the event: the lock's transient before it would set the
plot's scale), the measured growth rate's windows (sigma over
time and over drum speed) and the model's sigma(v) over the same speeds, every time counted from
the hub at rest (the instant the locked phase the model describes starts: tests of different
tires line up there). Small enough to travel with a worker's rows and sit in the batch's cache:
the ring speed is cut to ``MAX_POINTS`` by keeping each bucket's minimum and maximum in time
order (a stride would alias the oscillation; min/max keeps its envelope, which is what an
overlay compares)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

import numpy as np

MAX_POINTS = 3000  # ring-speed samples per event kept for the overlay


@dataclass(frozen=True)
class EventTrace:
    """What a batch keeps of one event's series: the ring speed (rad/s) from the hub's rest, and the
    measured and model growth rates (1/s) at each window's drum speed (m/s), times in s."""
    file: str
    tire: str
    event: int
    t_ring_from_rest_s: np.ndarray
    ring_speed_radps: np.ndarray  # measured (the hub is at rest: the ring's oscillation itself)
    t_sigma_from_rest_s: np.ndarray  # the growth rate's windows
    v_sigma_mps: np.ndarray  # the drum speed of each window
    sigma_measured_per_s: np.ndarray
    sigma_model_per_s: np.ndarray  # the model's sigma at each window's speed and the event's load

    @property
    def label(self) -> str:
        """The event as a legend names it: ``<log name> #<event> (<tire>)``."""
        from pathlib import Path

        return f"{Path(self.file).name} #{self.event} ({self.tire})"


def min_max(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` cut to at most ``max_points`` by each bucket's minimum and maximum, in time order."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size <= max_points:
        return t, y
    n = max_points // 2
    edges = np.linspace(0, t.size, n + 1).astype(int)
    keep = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = y[a:b]
        fin = np.isfinite(seg)
        if not fin.any():
            continue
        i, j = a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))
        keep += sorted({i, j})
    idx = np.asarray(keep, int)
    return t[idx], y[idx]


def event_trace(file: str, analysis, ea) -> EventTrace:
    """``analysis``: an ``analyze.Analysis``; ``ea``: one of its ``EventAnalysis``."""
    f = analysis.recording.frame
    e = ea.event
    t = f["t_s"].to_numpy()[e.i_rest:e.i_end].astype(float) - e.t_rest_s
    ring = f["ring_speed_radps"].to_numpy()[e.i_rest:e.i_end].astype(float)
    tr, yr = min_max(t, ring)
    g = ea.growth
    model = ea.modes.sigma(g.v_mps) if g.v_mps.size else np.zeros(0)
    return EventTrace(file, analysis.tire.name, e.index, tr, yr, np.asarray(g.t_s, float) - e.t_rest_s,
                      np.asarray(g.v_mps, float), np.asarray(g.sigma_per_s, float), np.asarray(model, float))


def traces_of(file: str, analysis) -> tuple[EventTrace, ...]:
    """The traces of every event of an analyzed log (``analysis``: an ``analyze.Analysis``)."""
    return tuple(event_trace(file, analysis, ea) for ea in analysis.events)


def to_plain(trace: EventTrace) -> dict:
    """JSON-ready (the cache's form, ``serialise.plain``): arrays as lists to 1e-6, NaN as None."""
    from .serialise import plain

    return plain(dataclasses.replace(trace, **{f.name: np.round(getattr(trace, f.name), 6) for f in fields(EventTrace)
                                                if isinstance(getattr(trace, f.name), np.ndarray)}))


def from_plain(doc: dict) -> EventTrace:
    """An ``EventTrace`` back from ``to_plain``'s form (None as NaN)."""
    arrays = {f.name for f in fields(EventTrace) if f.type == "np.ndarray"}
    return EventTrace(**{k: np.asarray([np.nan if v is None else v for v in doc[k]], float) if k in arrays else doc[k]
                         for k in (f.name for f in fields(EventTrace))})
