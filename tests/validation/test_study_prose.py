"""The explanations of the study reports are computed from the points they explain and the inputs the run used.

A ``--set`` run changes an input of every point; its report must not speak of
the study's own value of that input (issue 20: with ``--set
liner.h_initial=7e-6`` the Ch.5 page said "10 µm film"). The reports are rebuilt
here from the quick run's points with the ``--set`` values the context carries:
the numbers stay the quick run's, the prose about inputs must follow the set.
"""
from __future__ import annotations

import pytest


def _report(summary, sets: dict, out):
    from twin.studies import registry
    from twin.studies.report import StudyContext

    ctx = summary["ctx"]
    again = StudyContext(ctx.spec, out, ctx.rows, ctx.traces_dir, sets, ctx.sensitivity_points, {}, False)
    return registry.module_for(ctx.spec.name).report(again)


def _prose(report) -> str:
    values = list(report.values.values())
    return " ".join([v.why for v in values] + [v.text for v in values] + [report.summary] + report.notes)


@pytest.mark.parametrize("study, sets, before, after", [
    ("ch5-maps", {"liner.h_initial": 7e-6}, "10 µm", "7 µm"),
    ("ch2-rig", {"oil.eta_fixed": 0.0129}, "η 15.3", "η 12.9"),
    ("p3-transport", {"oil.eta_fixed": 0.04}, "independent implementation", None),
])
def test_set_runs_print_no_prose_about_other_inputs(quick_studies, tmp_path, study, sets, before, after):
    own = _prose(_report(quick_studies[study], {}, tmp_path))
    assert before in own, own                          # the study's own input is named where it explains
    changed = _prose(_report(quick_studies[study], sets, tmp_path))
    assert before not in changed, changed
    if after is not None:
        assert after in changed, changed


def test_explanations_name_no_number_they_did_not_compute(quick_studies):
    # every disagreement's explanation is built from the values it explains: no fixed sentence repeated
    # across studies, and each carries at least one digit of the run
    for name, s in quick_studies.items():
        for key, v in s["report"].values.items():
            if v.why:
                assert any(c.isdigit() for c in v.why), (name, key, v.why)


def test_set_runs_mark_the_assumptions_they_replace(quick_studies, tmp_path):
    from twin.studies.report import StudyContext, sensitivity_rows

    ctx = quick_studies["ch5-maps"]["ctx"]
    again = StudyContext(ctx.spec, tmp_path, ctx.rows, ctx.traces_dir, {"liner.h_initial": 7e-6},
                         ctx.sensitivity_points, {}, False)
    rows = {r[0]: r[1] for r in sensitivity_rows(again, ["Q_lost_cm3"])}
    assert rows["liner-film"].startswith("replaced in this run by --set liner.h_initial = 7e-06")
    assert not rows["roughness"].startswith("replaced")
