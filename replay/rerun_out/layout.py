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
  /event_<i>/sigma_per_s/measured      sigma_meas(t) and /upper, /lower (2 standard errors)
  /event_<i>/sigma_per_s/live          (live replay only) the causal estimate as it was computed
  /event_<i>/sigma_per_s/model         sigma_model(t) = sigma(v_drum(t), F_z(t))
  /event_<i>/sigma_per_s/zero          sigma = 0
  /event_<i>/frequency_hz/model        the model's mode frequency
  /event_<i>/sigma_vs_speed/...        sigma against drum speed as static 2-D geometry (no timeline):
                                       axes, the model's and the fitted sigma(v) (+-2 se), v* markers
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


def event_root(i: int) -> str:
    return f"/event_{i}"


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
ENVELOPE = (255, 127, 14)
ZERO = (128, 128, 128)
