"""The entity layout of every rigreplay recording (also in the README).

Timelines
  log_time_s            duration since the log's first sample (every series)
  log_time              absolute wall-clock time, when the log has absolute timestamps

Entities
  /signals/<role>                      measured channels in SI (ring_speed_radps, dyno_speed_mps,
                                       wheel_speed_radps, normal_load_n, brake_torque_nm, ...);
                                       NaN across a gap in the channel (the line breaks)
  /event_<i>/ring_speed_radps/measured the event's ring speed (log samples)
  /event_<i>/ring_speed_radps/model    the model's prediction (driven by measured drum speed & load)
  /event_<i>/ring_speed_radps/band     the torsional mode isolated (band-pass)
  /event_<i>/ring_speed_radps/envelope its envelope (and /envelope_neg mirrored)
  /event_<i>/ring_residual_radps/residual  measured - model ring speed; /rms_upper, /rms_lower: +-its RMS
                                       over the span the summary's ratio uses; /zero
  /event_<i>/ring_spectrogram/...      the ring speed's spectrogram (frequency against time after lock,
                                       dB below the peak) as a 2-D image with the model's mode
                                       frequencies over it (/modes/<j>), axes and the drum speed at
                                       the time ticks
  /event_<i>/<view>/marks/<kind>       vertical lines at the event's brake / lock / rest / stop in each
                                       time plot of the event (ring_speed_radps, ring_residual_radps,
                                       sigma_per_s)
  /marks/<view>/<kind>                 the same in the whole-log plots (drum, speeds, load, brake)
  /event_<i>/sigma_per_s/measured      sigma_meas(t) and /upper, /lower (2 standard errors)
  /event_<i>/sigma_per_s/live          (live replay only) the causal estimate as it was computed
  /event_<i>/sigma_per_s/model         sigma_model(t) = sigma(v_drum(t), F_z(t))
  /event_<i>/sigma_per_s/zero          sigma = 0
  /event_<i>/frequency_hz/model        the model's mode frequency
  /event_<i>/sigma_vs_speed/...        sigma against drum speed as static 2-D geometry (no timeline):
                                       axes, the model's and the fitted sigma(v) (+-2 se), v* markers
  /event_<i>/verdict                   markdown: v* measured (interval, or the status in words), the
                                       model's v*, the warnings count - the line above the event's plots
  /log/<message or topic>/<signal>     every signal of the log as the DBC / MCAP names it (the DBC's unit in
                                       its series name), mapped or not (log_signals.py; --signals limits)
  /events                              text log: brake, lock, drum stop, gaps, per event
  /summary                             markdown: tire, rig, v* measured vs model per event
  recording properties                 /__properties: tire, rig (every parameter), source
"""
from __future__ import annotations

TIMELINE = "log_time_s"
WALL_TIMELINE = "log_time"

SIGNALS = "/signals"
EVENTS = "/events"
SUMMARY = "/summary"
MARKS = "/marks"


def event_root(i: int) -> str:
    """The entity path under which event ``i``'s views lie: ``/event_<i>``."""
    return f"/event_{i}"


RING = "ring_speed_radps"  # below an event's root: its time plots, each a folder of series
RESIDUAL = "ring_residual_radps"
SIGMA = "sigma_per_s"
SPECTROGRAM = "ring_spectrogram"
SIGMA_OF_SPEED = "sigma_vs_speed"
VERDICT = "verdict"  # markdown: the event's answer in one line (verdict.py)

# the whole log's time plots, tabs of their own below the event's (a plot needs 60-80 points per
# time tick and room for its title: side by side, a small window's has neither): key -> (title,
# the signal roles it shows)
SIGNAL_VIEWS = {
    "drum": ("drum speed [m/s]", ("dyno_speed_mps",)),
    "brake": ("brake torque [N m]", ("brake_torque_nm",)),
    "speeds": ("hub, ring [rad/s]", ("wheel_speed_radps", "ring_speed_radps")),
    "load": ("normal load F_z [N]", ("normal_load_n",)),
}

# the event instants every time plot marks: kind -> colour (the Events log says when)
MARK_COLORS = {"brake": (255, 105, 180), "lock": (240, 200, 60), "rest": (170, 170, 170), "stop": (150, 150, 255)}


def marks_path(view_root: str, kind: str) -> str:
    """A view's marker line of one kind: ``view_root`` is an event's time plot
    (``/event_0/ring_speed_radps``) or a whole-log plot (``/marks/drum``)."""
    return f"{view_root}/marks/{kind}" if view_root.startswith("/event_") else f"{view_root}/{kind}"


# role -> (label with unit, colour) for the signal plots
SIGNAL_STYLE = {
    "ring_speed_radps": ("ring speed [rad/s]", (31, 119, 180)),
    "wheel_speed_radps": ("wheel (hub) speed [rad/s]", (255, 127, 14)),
    "dyno_speed_mps": ("drum speed [m/s]", (44, 160, 44)),
    "normal_load_n": ("normal load [N]", (148, 103, 189)),
    "brake_torque_nm": ("brake torque [N m]", (214, 39, 40)),
    "brake_pressure_pa": ("brake pressure [Pa]", (227, 119, 194)),
    "ring_twist_rad": ("ring-hub twist [rad]", (127, 127, 127)),
    "test_phase": ("test phase [code]", (188, 189, 34)),
}
MEASURED = (31, 119, 180)
MODEL = (214, 39, 40)
MODEL_UNDER = (240, 90, 90, 150)  # the model, wide and pale under the measured points (series ignore alpha)
ENVELOPE = (255, 127, 14)
ZERO = (128, 128, 128)
