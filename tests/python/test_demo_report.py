"""The demo's summary lines and report for a mission that grabbed nothing or never started:
no figure that only a driven mission has may be required."""
import json

from sylva import demo_mission as dm
from sylva.report import write_report


def test_localization_line_of_a_mission_that_never_drove():
    loc = {"source": "scan_to_map_icp", "status": "ok", "fixes_accepted": 0,
           "icp": {"scans": 0, "fixes_accepted": 0}, "error_m": None}
    line = dm.localization_line(loc)
    assert "0 scans" in line and "mean" not in line
    loc["error_m"] = {"mean": 0.01, "p95": 0.02, "max": 0.05}
    assert "mean 0.010 m, max 0.050 m" in dm.localization_line(loc)
    assert "simulator's pose" in dm.localization_line({"source": "machine_pose", "status": "ok", "fixes_accepted": 3})


def test_report_of_a_mission_that_did_not_start_says_why(tmp_path):
    summary = {"mission_status": "not_started", "not_started_reason": "no tree to select", "trees": [], "times": {}}
    path = write_report(str(tmp_path), summary, [("missing.png", "not drawn")])
    text = open(path).read()
    assert "no tree to select" in text and "not_started" in text
    assert json.loads(json.dumps(summary))  # the summary stays plain JSON


def test_report_names_what_generated_it(tmp_path):
    import pytest

    summary = {"mission_status": "finished", "trees": [], "times": {}}
    text = open(write_report(str(tmp_path / "script"), summary, [])).read()
    assert "by <code>sylva.report.write_report</code>" in text and "sylva demo" not in text
    text = open(write_report(str(tmp_path / "mine"), summary, [], generator="survey.py <north block>")).read()
    assert "by <code>survey.py &lt;north block&gt;</code>" in text and "sylva demo" not in text
    text = open(write_report(str(tmp_path / "demo"), summary, [], generator="sylva demo")).read()
    assert "by <code>sylva demo</code>" in text
    with pytest.raises(ValueError, match="generator"):
        write_report(str(tmp_path / "bad"), summary, [], generator=" ")
