"""Every place a result goes carries its warnings (issue 38.1 / 36.2): the .rrd's summary (first,
before the numbers), the HTML report, and the batch row's ``checks`` column; here provoked by a
tire file whose C_T is three times the tire's (model_disagrees) and whose radius is off (rolling_radius)."""
from __future__ import annotations

import tomllib

import pytest
import tomli_w

from rigreplay.replay.logs import LogOptions, analyze_log

from ..conftest import SAMPLES


@pytest.fixture(scope="module")
def warned(tmp_path_factory):
    doc = tomllib.loads((SAMPLES / "tires/tire2.toml").read_text())
    doc.update(ct_nms_per_rad=3 * doc["ct_nms_per_rad"], radius_m=0.35)
    tire = tmp_path_factory.mktemp("w") / "t.toml"
    tire.write_text(tomli_w.dumps(doc))
    return analyze_log(SAMPLES / "tire2_v10.blf", LogOptions(tire=tire))


def test_the_rrd_summary_opens_with_the_warnings(warned):
    from rigreplay.replay.rerun_out.send import summary_markdown

    text = summary_markdown(warned)
    head = text[: text.index("## Event 0")]
    assert "## Warnings" in head and "**model_disagrees**" in head and "**rolling_radius**" in head


def test_the_html_report_lists_them(warned):
    from rigreplay.replay.batch_table import event_rows, summary_frame
    from rigreplay.replay.report.html import document

    frame = summary_frame(event_rows("tire2_v10.blf", warned, None))
    page = document(title="t", frame=frame, logs=[(warned, {})])
    assert "Warnings (" in page and "<b>model_disagrees</b>" in page


def test_the_batch_row_carries_the_checks(warned):
    from rigreplay.replay.batch_table import event_rows

    (row,) = event_rows("tire2_v10.blf", warned, None)
    assert "[model_disagrees]" in row.checks and "[rolling_radius]" in row.checks
