"""Scenario files: parsing, validation against modelDescriptions, error messages naming file and key."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from twinscenarios import DEFAULT
from twinfakes import fake_descriptions
from twin.cli import parse_sets
from twin.errors import ScenarioError
from twin.loadprofile import LoadChange, LoadProfile
from twin.scenario import load_scenario, with_overrides
from twin.system import resolve


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT.read_text()
    assert old in text, old
    path = tmp_path / "scenario_bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def _error(path: Path, descriptions=None) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario = load_scenario(path)
        resolve(scenario, descriptions)
    return str(info.value)


def test_default_scenario_reads():
    s = load_scenario(DEFAULT)
    assert s.name == "default"
    assert s.run.order == ("Engine", "Lubricator", "RingPack")
    assert s.run.step_ns is None and s.run.step_angle == pytest.approx(math.radians(1.0), rel=1e-15)
    assert s.load == LoadProfile("cycles", 0.75, (LoadChange(4.0, 0.5, 0.0),))
    assert {c.topic for c in s.channels} >= {"/engine", "/lubricator", "/ringpack/pack", "/ringpack/ring{k}",
                                             "/liner/film"}
    assert s.record.path == Path("runs/default.mcap")


def test_default_scenario_resolves_against_the_interfaces(tmp_path):
    system = resolve(load_scenario(DEFAULT), fake_descriptions(tmp_path, rings=3, liner=4))
    topics = [c.topic for c in system.channels]
    assert topics.count("/ringpack/ring1") == 1 and "/ringpack/ring3" in topics and "/ringpack/ring4" not in topics
    film = next(c for c in system.channels if c.topic == "/liner/film")
    assert [f.name for f in film.fields] == ["y", "h"]
    assert film.fields[1].variables == ("liner.h[1]", "liner.h[2]", "liner.h[3]", "liner.h[4]")
    ring2 = next(c for c in system.channels if c.topic == "/ringpack/ring2")
    assert ring2.fields[0].name == "h_min" and ring2.fields[0].variables == ("ring[2].h_min",)


@pytest.mark.parametrize("old, new, key", [
    ("step_deg = 1.0 ", "# ", "run.step_deg"),                         # missing step
    ('[scenario]\nname = "default"\n', "[scenario]\n", "scenario.name"),  # missing key
    ("at = 4.0 ", "# ", "load.change[1].at"),
    ('oil_density_from = "Lubricator.oil_density"', "", "summary.oil_density_kg_m3"),
])
def test_missing_key_names_file_and_key(tmp_path, old, new, key):
    message = _error(_variant(tmp_path, old, new))
    assert "scenario_bad.toml" in message and f"'{key}'" in message


@pytest.mark.parametrize("old, new, key, words", [
    ("step_deg = 1.0 ", "step_deg = -1.0 ", "run.step_deg", "> 0"),
    ("step_deg = 1.0 ", "step_s = -0.001 ", "run.step_s", "> 0"),
    ("step_deg = 1.0 ", "step_s = 0.0 ", "run.step_s", "> 0"),
    ("cycles = 8.0 ", "cycles = -2.0 ", "run.cycles", "> 0"),
    ("initial = 0.75 ", "initial = 3.0 ", "load.initial", "<= 1.2"),
    ("every = 5 ", "every = 0 ", "channel[5].every", "1.."),
    ('algorithm = "gauss-seidel"', 'algorithm = "newton"', "run.algorithm", "jacobi"),
    ("cycles = 8.0 ", "cycles = 8.0\nstep_degs = 2.0 ", "run.step_degs", "unknown key"),
    ('from = "Engine.p_cyl"', 'from = "Engin.p_cyl"', "connection[5].from", "unknown FMU instance"),
    ('to = "RingPack.p_cyl"', 'to = "RingPack_p_cyl"', "connection[5].to", "Instance.variable"),
])
def test_bad_values_name_file_key_and_range(tmp_path, old, new, key, words):
    message = _error(_variant(tmp_path, old, new))
    assert "scenario_bad.toml" in message and f"'{key}'" in message and words in message


@pytest.mark.parametrize("old, new, key, words", [
    ('to = "RingPack.q_inj"', 'to = "RingPack.q_injected"', "connection[9].to", "has no variable 'q_injected'"),
    ('from = "Engine.p_scav"', 'from = "Engine.p_scavenge"', "connection[6].from", "has no variable"),
    ('from = "Engine.p_scav"', 'from = "Engine.load"', "connection[6].from", "is a input, expected output"),
    ('"ring[{k}].h_inlet"', '"ring[{k}].h_inlet_typo"', "channel[4].variables", "h_inlet_typo"),
    ("initial_load = 0.75 ", "initial_loadd = 0.75 ", "fmu.Engine.parameters.initial_loadd", "no variable"),
    ("initial_load = 0.75 ", 'initial_load = "high" ', "fmu.Engine.parameters.initial_load", "is Real"),
])
def test_unknown_fmu_variable_names_file_and_key(tmp_path, old, new, key, words):
    message = _error(_variant(tmp_path, old, new), fake_descriptions(tmp_path))
    assert "scenario_bad.toml" in message and f"'{key}'" in message and words in message


def test_unknown_variable_error_suggests_close_names(tmp_path):
    message = _error(_variant(tmp_path, 'to = "RingPack.q_inj"', 'to = "RingPack.q_inj_"'), fake_descriptions(tmp_path))
    assert re.search(r"closest inputs: .*q_inj", message)


def test_missing_fmu_file_names_key_and_tells_how_to_build(tmp_path):
    path = _variant(tmp_path, 'file = "../build/fmus/Engine.fmu"', 'file = "nowhere/Engine.fmu"')
    message = _error(path)
    assert "'fmu.Engine.file'" in message and "twin build" in message


def test_input_connected_twice_is_an_error(tmp_path):
    path = _variant(tmp_path, 'to = "RingPack.p_scav"', 'to = "RingPack.p_cyl"')
    message = _error(path)
    assert "'connection[6].to'" in message and "already connected" in message


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[run\n")
    assert "broken.toml" in _error(bad) and "not valid TOML" in _error(bad)
    assert "cannot read" in _error(tmp_path / "absent.toml")


def test_overrides_replace_parameters_length_and_folder(tmp_path):
    s = with_overrides(load_scenario(DEFAULT), parameters={"RingPack": {"nx": 60}}, fmu_dir=tmp_path,
                       cycles=2.0, algorithm="jacobi", record_path=tmp_path / "x.mcap")
    assert dict(s.fmu("RingPack").parameters)["nx"] == 60
    assert s.fmu("Engine").path == tmp_path.resolve() / "Engine.fmu"
    assert s.run.cycles == 2.0 and s.run.algorithm == "jacobi" and s.record.path == tmp_path / "x.mcap"
    with pytest.raises(ScenarioError, match="unknown FMU instance 'Pump'"):
        with_overrides(load_scenario(DEFAULT), parameters={"Pump": {"x": 1}})


def test_parse_sets_reads_toml_values():
    assert parse_sets(["RingPack.nx=120", "Engine.astern=true", "RingPack.ring[1].radius=0.2",
                       'RingPack.model_file="a b.toml"', "RingPack.cavitation=reynolds"]) == {
        "RingPack": {"nx": 120, "ring[1].radius": 0.2, "model_file": "a b.toml", "cavitation": "reynolds"},
        "Engine": {"astern": True}}
    with pytest.raises(ValueError, match="Instance.parameter=value"):
        parse_sets(["nx=3"])


def test_load_profile_steps_and_ramps():
    p = LoadProfile("cycles", 0.75, (LoadChange(2.0, 0.5, 0.0), LoadChange(3.0, 1.0, 2.0)))
    assert p.value(0.0) == 0.75 and p.value(1.999999) == 0.75
    assert p.value(2.0) == 0.5 and p.value(2.9) == 0.5
    assert p.value(4.0) == pytest.approx(0.75, rel=1e-15)    # half way up the ramp
    assert p.value(5.0) == 1.0 and p.value(50.0) == 1.0


def test_load_changes_must_not_overlap(tmp_path):
    path = _variant(tmp_path, "ramp = 0.0 ", "ramp = 2.0\n[[load.change]]\nat = 5.0\nto = 0.6\n#")
    message = _error(path)
    assert "'load.change[2].at'" in message and "ends at 6" in message


def test_unknown_variable_against_the_built_fmus(tmp_path, fmu_dir):
    from twinscenarios import write_scenario

    path = write_scenario(tmp_path, fmu_dir, name="typo", replace={'to = "RingPack.q_inj"': 'to = "RingPack.q_inject"'})
    message = _error(path)
    assert "scenario_typo.toml" in message and "'connection[9].to'" in message
    assert "RingPack.fmu has no variable 'q_inject'" in message and "q_inj" in message
    resolve(load_scenario(write_scenario(tmp_path, fmu_dir, name="fine")))   # the unchanged file resolves


def test_optional_channel_fields_are_recorded_if_the_fmu_has_them(tmp_path):
    """`optional` names outputs a newer FMU adds: skipped where missing, recorded where there."""
    from twinrecords import OLDER

    text = DEFAULT.read_text()
    for old, new in OLDER.items():
        text = text.replace(old, new)
    path = tmp_path / "scenario_optional.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    (tmp_path / "old").mkdir()
    (tmp_path / "new").mkdir()
    old = resolve(scenario, fake_descriptions(tmp_path / "old", gap=False))
    new = resolve(scenario, fake_descriptions(tmp_path / "new", gap=True))
    ring_old = [f.name for f in next(c for c in old.channels if c.topic == "/ringpack/ring1").fields]
    ring_new = [f.name for f in next(c for c in new.channels if c.topic == "/ringpack/ring1").fields]
    assert "h_gap" not in ring_old and ring_old[-1] == "regime" and ring_new[-2:] == ["h_gap", "regime"]
    assert (old.film, new.film) == ("h_min", "h_gap")
    bad = tmp_path / "scenario_typo.toml"
    bad.write_text(text.replace('optional = ["ring[{k}].h_gap"', 'optional = ["h_gap"'))
    with pytest.raises(ScenarioError, match=r"'\{k\}' must appear in the topic and in every variable"):
        load_scenario(bad)
