"""``twin study``: study files, points on Dask, resuming, failed points, --set, verdicts, the driver, the CLI.

Small study files written here (film points cost milliseconds) so that the
machinery is tested apart from the thesis's studies.
"""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from twin.errors import ScenarioError
from twin.studies.report import Value, verdict
from twin.studies.spec import Published, load_study, nearest_point, study_names
from twin.study import parse_study_sets, plan, read_rows, run_studies, study_folder

SLIDER = """\
name = "{name}"
title = "a steady barrel slider"
source = "test"
kind = "film"
metrics = ["load_kN_m", "p_max_MPa"]
traces = ["x", "p"]
sensitivity_at = [{{radius = 0.1, nx = {nx}}}]

[run]
profile = "barrel"
width = 3.0e-3
xh0 = 0.5
h0 = 10.0e-6
sliding_speed = 5.0
viscosity = 0.05

[[grid]]
radius = [0.05, 0.1, 0.2]
nx = [{nx}]

[[assumption]]
id = "bc"
text = "Reynolds condition"
alternative = {{cavitation = "half-sommerfeld"}}

[[published]]
id = "load_kN_m"
quantity = "load at r = 50 mm"
thesis = 1.0
unit = "kN/m"
tag = "D"
check = "rel"
tol = 0.5
"""


def write_study(tmp_path, name="slider", nx=100, text=SLIDER):
    path = tmp_path / f"{name}.toml"
    path.write_text(text.format(name=name, nx=nx))
    return path


def test_shipped_studies_load_and_plan_both_grids():
    names = study_names()
    assert names == sorted(["a1-slider", "ch2-rig", "ch3-curvature", "ch3-optimal-radius", "p3-transport",
                            "p2-large-bore", "ch5-maps", "ch6-rig"])
    for name in names:
        for quick in (False, True):
            spec = load_study(name, quick=quick)
            tasks = plan(spec)
            assert len(tasks) >= len(spec.points()) > 0
            assert {p.id for p in spec.published}, name


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace('kind = "film"', 'kind = "film"\ncolour = 3'), "key 'colour': unknown key"),
    (lambda t: t.replace('name = "slider"', 'name = "other"'), "must equal the file name"),
    (lambda t: t.replace('radius = [0.05, 0.1, 0.2]', 'radius = ["big"]'), "needs a [cases.radius] table"),
    (lambda t: t.replace('check = "rel"', 'check = "close"'), "key 'published[1].check'"),
    (lambda t: t.replace('viscosity = 0.05', 'viscosity = 0.05\nbore = 0.5'), "not a film-study key"),
    (lambda t: t.replace('[[grid]]', '[grid2]'), "key 'grid': missing"),
])
def test_bad_study_files_name_file_and_key(tmp_path, edit, message):
    path = tmp_path / "slider.toml"
    path.write_text(edit(SLIDER.format(name="slider", nx=100)))
    with pytest.raises(ScenarioError) as err:
        load_study(str(path))
    assert str(path) in str(err.value) and message in str(err.value)


def test_unknown_study_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="no such study.*ch5-maps"):
        load_study("ch9-nothing")


def test_bad_override_and_set_fail_before_running():
    spec = load_study("ch6-rig", quick=True)
    with pytest.raises(ValueError, match="ring\\[1\\].width.*allowed range|outside"):
        plan(spec, {"ring[1].width": 5.0})
    with pytest.raises(ValueError, match="varies it on its grid"):
        plan(spec, {"rpm": 30.0})
    with pytest.raises(ValueError, match="unknown parameter 'ring\\[7\\].radius'"):
        plan(spec, {"ring[7].radius": 0.1})


def test_set_values_and_folder_beside_the_thesis(tmp_path):
    sets = parse_study_sets(["ring[1].width=0.003", "liner.supply=1", 'pressure="none"'])
    assert sets == {"ring[1].width": 0.003, "liner.supply": 1.0, "pressure": "none"}
    spec = load_study("ch6-rig")
    assert study_folder(tmp_path, spec, {}) == tmp_path / "ch6-rig"
    assert study_folder(tmp_path, spec, {"ring[1].width": 0.003}).name == "ch6-rig+ring[1].width=0.003"
    assert study_folder(tmp_path, load_study("ch6-rig", quick=True), {}).name == "ch6-rig-quick"
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_study_sets(["nothing"])


def test_nearest_grid_point():
    points = [{"r": 0.05, "I": 0.1}, {"r": 0.0962, "I": 0.1}, {"r": 0.2, "I": 0.1}, {"r": 0.1, "case": "x"}]
    assert nearest_point(points, {"r": 0.1, "I": 0.1}) == {"r": 0.0962, "I": 0.1}
    assert nearest_point(points, {"r": 0.5, "I": 0.1}) is None          # more than 10 % away
    assert nearest_point(points, {"r": 0.1, "case": "x"}) == {"r": 0.1, "case": "x"}


def test_run_resume_fresh_and_failed_points(tmp_path):
    path = write_study(tmp_path)
    out = tmp_path / "out"
    (first,) = run_studies([str(path)], out=out, workers=1, progress=False)
    folder = out / "slider"
    rows = read_rows(folder / "points.csv")
    header = (folder / "points.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["radius", "nx"] and "load_kN_m" in header and "p_max_MPa" in header
    assert [r["status"] for r in rows] == ["ok"] * 4                  # 3 grid points + 1 sensitivity point
    assert [r["variant"] for r in rows] == ["", "", "", "bc"]
    assert len(list((folder / "traces").glob("*.npz"))) == 4
    assert first["reused"] == 0 and (folder / "report.md").is_file()
    loads = [r["load_kN_m"] for r in rows[:3]]
    assert loads[0] < loads[1]                                        # flatter barrel, more load at h0 10 um
    (again,) = run_studies([str(path)], out=out, workers=0, progress=False)
    assert again["reused"] == 4 and read_rows(folder / "points.csv") == rows
    (fresh,) = run_studies([str(path)], out=out, workers=0, progress=False, fresh=True)
    assert fresh["reused"] == 0
    assert [r["load_kN_m"] for r in read_rows(folder / "points.csv")[:3]] == loads   # in-process = on Dask
    # a failing point (the solver needs nx >= 10) is kept with its message
    write_study(tmp_path, nx=5)
    (bad,) = run_studies([str(path)], out=out, workers=0, progress=False)
    rows = read_rows(folder / "points.csv")
    assert bad["failed"] == 4 and all(r["status"] == "failed" and "nx" in r["message"] for r in rows)
    assert "## Failed points" in bad["report_path"].read_text()


def test_report_verdicts():
    def pub(check, thesis, tol=0.0):
        return Published("x", "q", thesis, "mm", "T", check, tol, "")

    assert verdict(pub("rel", 100, 0.03), Value(102.0)) == "agrees"
    assert verdict(pub("rel", 100, 0.03), Value(110.0)) == "disagrees (+10%)"
    assert verdict(pub("abs", 2.0, 1.0), Value(3.5)).startswith("disagrees (+1.5")
    assert verdict(pub("range", [3.0, 4.5]), Value(5.0)).startswith("disagrees (+0.5")
    assert verdict(pub("below", 50), Value(47.0)) == "agrees"
    assert verdict(pub("above", 500), Value(400.0)) == "disagrees (-20%)"
    assert verdict(pub("trend", True), Value(False)) == "disagrees"
    assert verdict(pub("trend", True), Value(True)) == "agrees"
    assert verdict(pub("info", "x"), Value(None, "text")) == "shown"
    assert verdict(pub("rel", 100, 0.03), None) == "not computed"
    assert verdict(pub("rel", 100, 0.03), Value(math.nan)) == "not computed"


def test_driver_from_tdc_equals_simulate_and_starts_anywhere():
    import ringpack

    from twin.studies.driver import run_cycles
    from twin.studies.metrics import CycleRun, lost_between, stroke_losses, window_lost, window_slice

    model = ringpack.apply_overrides(ringpack.load_model("models/reciprocating_rig.toml"), {"nx": 60})
    a = ringpack.simulate(model, 1.0, 60.0, step_deg=4.0)
    b = run_cycles(model, 1.0, 60.0, step_deg=4.0)
    for name in a.ring:
        np.testing.assert_array_equal(a.ring[name], b.ring[name])
    for name in a.pack:
        np.testing.assert_array_equal(a.pack[name], b.pack[name])
    c = run_cycles(model, 1.0, 60.0, start_deg=180.0, step_deg=4.0)
    assert math.degrees(c.crank_angle[0]) == pytest.approx(184.0)
    assert math.degrees(c.crank_angle[-1]) == pytest.approx(540.0)
    assert abs(c.pack["budget_error"]).max() < 1e-9
    # the losses of the strokes add up to the window's, every reversal booked once
    run = CycleRun(c, model, {}, window_slice(c.time.size, 4.0, "all"), np.ones(c.time.size))
    assert stroke_losses(run).sum() == pytest.approx(sum(window_lost(run)), rel=1e-12, abs=1e-18)
    assert len(stroke_losses(run)) == 2
    assert lost_between(run, -1, c.time.size - 1) == window_lost(run)


def test_cli_list_and_bad_use(capsys):
    from twin.cli import main

    assert main(["study", "list"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in study_names())
    assert main(["study", "run", "ch9-nothing"]) == 1
    assert "no such study" in capsys.readouterr().err
    assert main(["study", "run"]) == 1
    assert "at least one study name" in capsys.readouterr().err
    assert main(["study", "all", "ch5-maps"]) == 1
    assert main(["study", "run", "ch6-rig", "--set", "rpm=20"]) == 1
    assert "varies it on its grid" in capsys.readouterr().err


def test_cli_unwritable_output_fails_before_running(tmp_path, capsys):
    from twin.cli import main

    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    assert main(["study", "run", "a1-slider", "--out", str(blocked / "out"), "--workers", "0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("twin study: ") and str(blocked) in err and "Traceback" not in err


def test_cli_run_writes_the_study_folder(tmp_path, capsys):
    from twin.cli import main

    path = write_study(tmp_path, text=textwrap.dedent(SLIDER))
    assert main(["study", "run", str(path), "--out", str(tmp_path / "o"), "--workers", "0", "--no-progress"]) == 0
    assert "slider" in capsys.readouterr().out
    assert (tmp_path / "o" / "slider" / "points.csv").is_file()


def _pub(check, thesis, tol=0.0, noise=0.0, role="prediction", note=""):
    return Published("x", "q", thesis, "mm", "S", check, tol, "", role, note, noise)


def test_verdicts_that_can_fail():
    from twin.studies.report import judge

    # a trend that states a magnitude ("slightly above": at most x1.5) fails at x17
    slightly = _pub("ratio", [1.0, 1.5])
    assert judge(slightly, Value(17.0, span=(6.0, 17.0)))[0] == "disagrees"
    assert "×17" in judge(slightly, Value(17.0, span=(6.0, 17.0)))[1]
    assert judge(slightly, Value(1.2, span=(1.1, 1.2)))[0] == "agrees"
    assert judge(slightly, Value(0.9))[0] == "disagrees"                  # below: not "above"
    # a trend decided by differences below the noise threshold is not resolved, whichever way it came out
    noisy = _pub("trend", True, noise=0.01)
    assert judge(noisy, Value(True, spread=6e-5))[0] == "not resolved"
    assert judge(noisy, Value(False, spread=6e-5))[0] == "not resolved"
    assert judge(noisy, Value(True, spread=0.05))[0] == "agrees"
    assert judge(_pub("abs", 0.25, 0.05, noise=0.01), Value(0.25, spread=8e-4))[0] == "not resolved"
    # an optimum at the grid's end is not bracketed: it agrees only with a thesis value at that end
    assert judge(_pub("abs", 75, 25), Value(50.0, edge=True))[0] == "disagrees"
    assert judge(_pub("abs", 75, 25), Value(50.0))[0] == "agrees"
    assert judge(_pub("abs", 400, 25), Value(400.0, edge=True))[0] == "agrees"
    # a range judged on every value of the set, not on one of them
    window = _pub("range", [9.0, 14.0])
    assert judge(window, Value(64.2, span=(40.2, 64.2)))[0] == "disagrees"
    assert judge(window, Value(13.0, span=(8.0, 13.0)))[0] == "disagrees"
    assert judge(window, Value(13.0, span=(10.0, 13.0)))[0] == "agrees"
    # a value under two readings of an unstated input: agrees only if it agrees under both
    coulomb = _pub("rel", 33.4, 0.15)
    both = Value(30.0, band=(("σ = 1.1 Ra", Value(31.0)),))
    one = Value(30.0, band=(("σ = 1.1 Ra", Value(20.0)),))
    assert judge(coulomb, both)[0] == "agrees" and "σ = 1.1 Ra" in judge(coulomb, both)[1]
    assert judge(coulomb, one)[0] == "depends" and "disagrees (-40%) at σ = 1.1 Ra" in judge(coulomb, one)[1]


def test_only_predictions_are_counted():
    from types import SimpleNamespace

    from twin.studies.validation_doc import headline, tally

    rows = (Published("a", "calibrated onset", 30, "deg", "S", "abs", 5, "", "calibrated", "chosen to fit"),
            Published("b", "inlet at the edge", True, "", "S", "trend", 0, "", "construction", "pinned"),
            Published("c", "a prediction", 10, "%", "S", "abs", 3, ""),
            Published("d", "a noisy trend", True, "", "S", "trend", 0, "", "prediction", "", 0.01))
    report = SimpleNamespace(values={"a": Value(30.0), "b": Value(True), "c": Value(2.7), "d": Value(True, spread=1e-4)})
    t = tally(SimpleNamespace(published=rows), report)
    assert (t["agrees"], t["disagrees"], t["not resolved"], t["judged"]) == (0, 1, 1, 2)
    assert t["roles"] == {"calibrated": 1, "construction": 1}
    assert headline(t) == "0/2 (1 not resolved)"


def test_rows_that_are_not_predictions_must_say_what_they_are(tmp_path):
    text = SLIDER.format(name="slider", nx=100).replace('check = "rel"', 'check = "rel"\nrole = "calibrated"')
    path = tmp_path / "slider.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match="role_note"):
        load_study(str(path))
    path.write_text(text + 'role_note = "fitted"\n')
    assert not load_study(str(path)).published[0].counted


def test_driver_runin_starts_from_the_end_state_with_counters_at_zero():
    import ringpack

    from twin.studies.driver import run_cycles

    model = ringpack.apply_overrides(ringpack.load_model("models/reciprocating_rig.toml"), {"nx": 60})
    two = run_cycles(model, 2.0, 60.0, start_deg=180.0, step_deg=4.0)
    warm = run_cycles(model, 1.0, 60.0, start_deg=180.0, step_deg=4.0, runin_cycles=1)
    n = warm.time.size
    np.testing.assert_allclose(warm.ring["h_min"], two.ring["h_min"][n:], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(warm.crank_angle, two.crank_angle[:n])           # the same angles, restarted
    assert abs(warm.pack["budget_error"]).max() < 1e-9
    with pytest.raises(ringpack.InputError, match="whole number"):
        run_cycles(model, 1.0, 60.0, step_deg=4.0, runin_cycles=0.5)


def test_assumption_bands_need_whole_grid_products(tmp_path):
    text = SLIDER.format(name="slider", nx=100).replace('alternative = {cavitation = "half-sommerfeld"}',
                                                        'alternative = {cavitation = "half-sommerfeld"}\n'
                                                        'at_grid = [1]\nlabel = "half-Sommerfeld"')
    text = text.replace('tol = 0.5', 'tol = 0.5\nband = ["bc"]')
    path = tmp_path / "slider.toml"
    path.write_text(text)
    spec = load_study(str(path))
    assert spec.assumptions[0].at_grid == (1,) and spec.published[0].band == ("bc",)
    assert len(plan(spec)) == 6                                            # 3 points + all 3 again
    (summary,) = run_studies([str(path)], out=tmp_path / "out", workers=0, progress=False)
    band = summary["report"].values["load_kN_m"].band if "load_kN_m" in summary["report"].values else ()
    assert [label for label, _ in band] == ["half-Sommerfeld"]
    path.write_text(text.replace('band = ["bc"]', 'band = ["nothing"]'))
    with pytest.raises(ScenarioError, match="not an assumption with an alternative"):
        load_study(str(path))
