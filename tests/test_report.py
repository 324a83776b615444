"""The reproduce report (:mod:`impctl.runners.report`): tally and report.md from records."""

from __future__ import annotations

from impctl.runners.report import record_status, report_markdown, summary


def _check(metric, passed, finding=None):
    c = {
        "metric": metric,
        "seed": 1.0,
        "impctl": 1.5,
        "rule": "rel 1%",
        "passed": passed,
        "source": "Fig. 1",
    }
    if finding:
        c["finding"] = {"reason": "the seed's figure is read off", "evidence": "tests/t.py::x"}
    return c


def test_statuses_tally_and_markdown():
    recs = [
        {"scenario": "ok", "checks": [_check("a", True)]},
        {"scenario": "found", "checks": [_check("a", True), _check("b", False, finding=True)]},
        {"scenario": "miss", "checks": [_check("a", False)]},
        {"scenario": "broken", "error": "ScenarioError: bad", "checks": []},
        {"scenario": "empty", "checks": []},
    ]
    for r in recs:
        r["status"] = record_status(r)
    assert [r["status"] for r in recs] == ["ok", "findings", "fail", "error", "error"]
    rep = summary(recs, ["found [variant v]"], 3.0)
    assert (rep["checks_passed"], rep["checks_total"], rep["checks_findings"]) == (2, 4, 1)
    assert rep["checks_unexplained"] == 1
    assert rep["scenarios_failed"] == ["miss", "broken", "empty", "found [variant v]"]
    md = report_markdown(recs, rep, workers=2)
    assert "5 scenarios, 2/4 checks within tolerance, 1 misses recorded as findings" in md
    assert "- `a` **FAIL**: no finding recorded for this miss" in md
    assert "- `b` (finding): the seed's figure is read off (evidence: `tests/t.py::x`)" in md
    assert "**cannot run** (a failure): ScenarioError: bad" in md
    assert "**no checks**" in md
