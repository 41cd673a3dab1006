"""Every output renders an event of every v* status: the JSON, the batch table, the text
summary, the .rrd's markdown and the file itself, the HTML report. A field that is None for a
status (no v*, no interval, no growth series) must not crash any of them (the export once died
formatting a None peak sigma on every not_observable event)."""
from __future__ import annotations

import dataclasses
import json

import pytest

from rigreplay.replay.analysis.oscillation import EMPTY_GROWTH, VStar
from rigreplay.replay.analysis.result import Method, Status, measured_text, to_json

from .rrd_read import rrd_verify

# what each status carries (the rest None), as the estimators set them
CARRIES = {
    Status.MEASURED: dict(v_star_mps=4.7, ci_mps=(4.5, 4.9)),
    Status.ABOVE: dict(bound_mps=9.0),
    Status.BELOW: dict(bound_mps=2.0),
    Status.NOT_OBSERVABLE: dict(amplitude_to_noise=1.4),
    Status.STABLE_ABOVE_FLOOR: {},
    Status.INCONCLUSIVE: {},
    Status.NONLINEAR: dict(amplitude_to_noise=40.0),
}


def with_status(analysis, status: Status, method: Method):
    """The sample analysis with its event's v* replaced; without a growth series unless
    measured (what the estimator leaves when no fit was possible)."""
    events = []
    for ea in analysis.events:
        vs = VStar(reason=f"as {status}", status=status, method=method,
                   **{"v_star_mps": None, "ci_mps": None, **CARRIES[status]})
        growth = ea.growth if status == Status.MEASURED else EMPTY_GROWTH
        events.append(dataclasses.replace(ea, v_star_measured=vs, growth=growth,
                                          estimate=dataclasses.replace(ea.estimate, v_star=vs, growth=growth)))
    return dataclasses.replace(analysis, events=events)


@pytest.mark.parametrize("status", list(Status))
def test_every_output_renders_every_status(tire2_analysis, status, tmp_path, capsys):
    from rigreplay.replay.batch_table import event_rows, summary_frame
    from rigreplay.replay.commands._log_args import print_summary
    from rigreplay.replay.report.html import document
    from rigreplay.replay.rerun_out.rrd_file import write_rrd
    from rigreplay.replay.rerun_out.send import summary_markdown

    method = Method.LINEAR
    a = with_status(tire2_analysis, status, method)
    event = a.summary().events[0]
    assert event.v_star_measured_status is status
    # JSON: plain values, the status and method by name
    js = json.loads(json.dumps(to_json(a.summary())))
    assert js["events"][0]["v_star_measured_status"] == status.value
    assert js["events"][0]["v_star_measured_method"] == method.value
    assert js["events"][0]["v_star_measured_mps"] == CARRIES[status].get("v_star_mps")
    # the batch table: one row, the status as its value
    frame = summary_frame(event_rows("sample.blf", a, None))
    assert frame["status"].to_list() == [status.value] and frame["method"].to_list() == [method.value]
    # the text outputs say the same words
    words = measured_text(event)
    md = summary_markdown(a)
    assert words in md and status.value in md
    print_summary(a)
    assert words in capsys.readouterr().out
    # the .rrd is written and verifies
    write_rrd(a, tmp_path / "x.rrd")
    res = rrd_verify(tmp_path / "x.rrd")
    assert res.returncode == 0, res.stderr
    # the report (table and text; the figures are test_report's)
    page = document(title="x", frame=frame, logs=[(a, {})])
    assert status.value in page and "None" not in page.split("<h3>")[1].split("</h3>")[0]
    from rigreplay.replay.analysis.result import STATUS_WORDS

    assert f'title="{status.value}">{STATUS_WORDS[status]}</td>' in page  # the table says it in words
