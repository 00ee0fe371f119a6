"""Ring-pack model files: loading, unit conversions, validation messages, overrides.

Published numbers are from H. T. Overgaard, PhD thesis, DTU (2018), Tables 2.1,
5.1 and 6.1 (physics.md §12).
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from ringpack.errors import ModelFileError
from ringpack.model import CAVITATION_MODELS, PackModel
from ringpack.model_io import load_model, model_from_toml_string, model_to_dict
from ringpack.model_overrides import apply_overrides, override_names
from ringpack.profile import BarrelProfile, TabulatedProfile

MODELS = Path(__file__).resolve().parents[2] / "models"
MODEL_FILES = sorted(MODELS.glob("*.toml"))
RING_PACK_FILES = [p for p in MODEL_FILES
                   if not p.name.startswith(("engine_", "lubricator_", "scenario_"))]

# A small valid model; the bad-file tests change one line of it.
BASE = """\
name = "test"
source = "unit test"
[geometry]
bore_mm = 130.0
crank_radius_mm = 45.0
rod_length_mm = 150.0
[[ring]]
width_mm = 2.96
radius_mm = 200.0
xh0 = 0.5
tangential_force_N = 33.2
pressure_drop = 0.5
[[ring]]
width_mm = 2.96
radius_mm = 200.0
xh0 = 0.5
p_spring_kPa = 100.0
offset_mm = 10.0
[oil]
nu40_cSt = 220.0
nu100_cSt = 19.5
density_kg_m3 = 930.0
[surface]
ra_ring_um = 1.0
ra_liner_um = 1.0
[contact]
mu_s = 0.16
[liner]
h_initial_um = 5.0
cell_size_mm = 0.5
[numerics]
nx = 100
"""


def _write(tmp_path, text, name="bad_model.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _changed(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def test_model_files_present():
    names = {p.name for p in RING_PACK_FILES}
    assert {"floating_liner_rig.toml", "curvature_study.toml", "large_bore_p3.toml",
            "ring_curvature_p2.toml", "4t50mex_2ring.toml", "4t50mex_pack4.toml",
            "reciprocating_rig.toml"} <= names


@pytest.mark.parametrize("path", RING_PACK_FILES, ids=lambda p: p.name)
def test_every_model_file_loads(path):
    model = load_model(path)
    assert isinstance(model, PackModel) and model.n_rings >= 1
    assert model.path == str(path)
    assert model.geometry.stroke == pytest.approx(2.0 * model.geometry.crank_radius, rel=1e-15)
    assert model.liner.cell_size <= min(r.width for r in model.rings) / 4.0 * (1 + 1e-9)
    json.dumps(model_to_dict(model))          # JSON-able metadata


def test_table_2_1_tangential_force_to_spring_pressure():
    """Table 2.1: F_tan 33.2 N, D 130 mm, l0 2.96 mm -> p_sp = 2 F_tan/(D l0) = 172.8 kPa.

    The formula gives 172.56 kPa; the table's 33.2 N is rounded to three digits
    (33.15-33.25 N spans 172.30-172.82 kPa), so the source supports 0.15 %, not 0.1 %.
    """
    for name in ("floating_liner_rig.toml", "curvature_study.toml"):
        ring = load_model(MODELS / name).rings[0]
        assert ring.width == pytest.approx(2.96e-3, rel=1e-12)
        assert ring.p_spring == pytest.approx(172.8e3, rel=1.5e-3)
        assert ring.p_spring == pytest.approx(2 * 33.2 / (0.130 * 2.96e-3), rel=1e-12)


def test_table_6_1_segment_as_equivalent_bore():
    """Table 6.1: segment b = 30 mm as bore D = b/pi; 80 N over b l0 = 533.3 kPa."""
    model = load_model(MODELS / "reciprocating_rig.toml")
    assert math.pi * model.geometry.bore == pytest.approx(0.030, rel=1e-12)
    assert model.rings[0].p_spring == pytest.approx(80.0 / (0.030 * 5e-3), rel=1e-12)
    assert model.contact.mu_s == 0.20


def test_table_5_1_values_and_derived_quantities():
    model = load_model(MODELS / "4t50mex_2ring.toml")
    assert [r.p_spring for r in model.rings] == [44.92e3, 44.92e3]
    assert [r.pressure_drop for r in model.rings] == [0.50, 0.75]
    assert [r.profile.radius for r in model.rings] == [0.100, 0.240]
    assert model.oil.eta_fixed == pytest.approx(35e-3, rel=1e-12)
    assert model.quill.volume_per_injection == pytest.approx(0.35e-6, rel=1e-12)
    assert model.quill.cycles_per_injection == 2 and model.quill.position == 0.2
    # sigma = 1.1 Ra on each surface (thesis), composite sqrt(2)*0.55 um, equal -> Vr = 0
    assert model.surface.sigma == pytest.approx(math.sqrt(2) * 0.55e-6, rel=1e-12)
    assert model.surface.variance_ratio == pytest.approx(0.0, abs=1e-15)
    # equal materials: E' = E/(1 - nu^2) (physics.md §7)
    assert model.contact.E_composite == pytest.approx(120e9 / (1 - 0.26 ** 2), rel=1e-12)
    assert model.numerics.max_step_angle == pytest.approx(math.radians(0.5), rel=1e-12)


def test_pack4_walther_oil_and_temperatures():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    assert model.n_rings == 4 and model.oil.eta_fixed == 0.0
    offsets = [r.offset for r in model.rings]
    assert offsets == sorted(offsets)
    assert model.liner.T_top == pytest.approx(358.15) and model.liner.T_bottom == pytest.approx(348.15)
    assert model.liner.n_samples == 460 and model.numerics.cavitation == "reynolds"


def test_tabulated_profile_file_and_inline_table(tmp_path):
    model = load_model(MODELS / "floating_liner_rig.toml")
    profile = model.rings[0].profile
    assert isinstance(profile, TabulatedProfile)
    assert profile.xh0 == pytest.approx(0.65, abs=1e-9)
    text = _changed("width_mm = 2.96\nradius_mm = 200.0\nxh0 = 0.5\ntangential",
                    "profile_x_mm = [0.0, 1.0, 2.96]\nprofile_height_um = [3.0, 0.0, 2.0]\ntangential")
    inline = model_from_toml_string(text, "inline.toml")
    assert inline.rings[0].width == pytest.approx(2.96e-3, rel=1e-12)
    assert inline.rings[0].profile.f(0.0) == pytest.approx(3e-6, rel=1e-12)


def _message(tmp_path, text, name="bad_model.toml"):
    path = _write(tmp_path, text, name)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert name in message, message
    return message


@pytest.mark.parametrize("old, new, key, allowed", [
    ("width_mm = 2.96", "width_mm = -1.0", "ring[1].width_mm = -1", "(0, 50]"),
    ("xh0 = 0.5", "xh0 = 1.3", "ring[1].xh0 = 1.3", "[0, 1]"),
    ("radius_mm = 200.0", "radius_mm = 1.0", "ring[1].radius_mm = 1", "(1.48, 100000]"),
    ("nx = 100", "nx = 5", "numerics.nx = 5", "[10, 100000]"),
    ("nu40_cSt = 220.0", "nu40_cSt = -220.0", "oil.nu40_cSt = -220", "(0, 10000]"),
    ("nu40_cSt = 220.0", "nu40_cSt = 19.0", "oil.nu40_cSt = 19", "(19.5, 10000]"),
    ("density_kg_m3 = 930.0", "density_kg_m3 = inf", "oil.density_kg_m3 = inf", "[500, 2000]"),
    ("cell_size_mm = 0.5", "cell_size_mm = 0.8", "liner.cell_size_mm = 0.8", "(0, 0.74]"),
    ("offset_mm = 10.0", "offset_mm = 1.0", "ring[2].offset_mm = 1", "[2.96, 1000]"),
    ("tangential_force_N = 33.2", "tangential_force_N = -1.0", "ring[1].tangential_force_N = -1",
     "[0, 1924]"),
])
def test_out_of_range_messages_name_file_key_and_range(tmp_path, old, new, key, allowed):
    message = _message(tmp_path, _changed(old, new))
    assert key in message and allowed in message, message
    assert "is outside the allowed range" in message


def test_unknown_key_is_rejected(tmp_path):
    message = _message(tmp_path, _changed("nu40_cSt", "nu40_cst"))
    assert "oil.nu40_cst" in message and "nu40_cSt" in message, message   # the key and the allowed keys
    message = _message(tmp_path, BASE + "[engine]\nrpm = 100\n")
    assert "'engine'" in message and "numerics" in message, message


def test_missing_required_key_is_named(tmp_path):
    message = _message(tmp_path, _changed("bore_mm = 130.0\n", ""))
    assert "missing required key geometry.bore_mm" in message, message
    message = _message(tmp_path, _changed("pressure_drop = 0.5\n", ""))
    assert "ring[1].pressure_drop" in message, message


def test_other_file_errors(tmp_path):
    assert "give only one of" in _message(tmp_path, _changed("p_spring_kPa = 100.0",
                                                             "p_spring_kPa = 1.0\nradial_load_N = 2.0"))
    assert "must be an integer" in _message(tmp_path, _changed("nx = 100", "nx = 100.0"))
    assert "is not one of" in _message(tmp_path, BASE.replace("nx = 100", 'cavitation = "swift"'))
    assert "not valid TOML" in _message(tmp_path, BASE.replace("[oil]", "[oil"))
    message = _message(tmp_path, _changed("radius_mm = 200.0\n", ""))
    assert message.count("bad_model.toml") == 1 and "missing required key ring[1].radius_mm" in message
    message = _message(tmp_path, _changed("width_mm = 2.96\nradius_mm = 200.0\nxh0 = 0.5\n",
                                          'profile_file = "no_such_profile.csv"\n'))
    assert "ring[1].profile_file" in message and "no_such_profile.csv" in message, message


def test_missing_file_is_named(tmp_path):
    path = tmp_path / "no_such_model.toml"
    with pytest.raises(ModelFileError, match="no_such_model.toml"):
        load_model(path)


def test_models_are_frozen():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.geometry.bore = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.rings[0].p_spring = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.numerics = None
    assert isinstance(model.rings, tuple)


@pytest.mark.parametrize("path", RING_PACK_FILES, ids=lambda p: p.name)
def test_override_round_trip(path):
    model = load_model(path)
    params = override_names(model)
    assert len({p.name for p in params}) == len(params)
    for p in params:
        assert p.min <= p.value <= p.max, p
        assert p.unit and p.description
    same = apply_overrides(model, {p.name: p.value for p in params})
    assert same == model


def test_overrides_change_only_what_they_name():
    model = load_model(MODELS / "4t50mex_pack4.toml")
    ratio = model.surface.sigma_liner / model.surface.sigma_ring
    new = apply_overrides(model, {"ring[2].radius": 0.3, "roughness.sigma": 2e-6, "cavitation": 0,
                                  "thesis_mode": 1, "nx": 150.0, "max_step_angle": 0.01})
    assert new.rings[1].profile == BarrelProfile(2.96e-3, 0.3, 0.5)
    assert new.rings[0] == model.rings[0] and new.rings[2:] == model.rings[2:]
    assert new.surface.sigma == pytest.approx(2e-6, rel=1e-12)
    assert new.surface.sigma_liner / new.surface.sigma_ring == pytest.approx(ratio, rel=1e-12)
    assert new.numerics.cavitation == CAVITATION_MODELS[0] and new.numerics.thesis_mode is True
    assert new.numerics.nx == 150 and new.oil == model.oil
    assert model.rings[1].profile.radius == 0.240            # the input is unchanged
    values = {p.name: p.value for p in override_names(new)}
    assert values["ring[2].radius"] == 0.3 and values["cavitation"] == 0.0


def test_tabulated_ring_has_no_shape_overrides():
    model = load_model(MODELS / "floating_liner_rig.toml")
    names = {p.name for p in override_names(model)}
    assert "ring[1].p_spring" in names and "ring[1].radius" not in names
    with pytest.raises(ModelFileError, match=r"unknown parameter 'ring\[1\].radius'"):
        apply_overrides(model, {"ring[1].radius": 0.3})


@pytest.mark.parametrize("overrides, expected", [
    ({"ring[1].xh0": 1.3}, "override: ring[1].xh0 = 1.3 is outside the allowed range [0, 1]"),
    ({"ring[1].width": -1e-3},
     "override: ring[1].width = -0.001 is outside the allowed range (0, 0.05] m"),
    ({"ring[2].radius": 1e-3},
     "override: ring[2].radius = 0.001 is outside the allowed range (0.00148, 100] m"),
    ({"nx": 5}, "override: nx = 5 is outside the allowed range [10, 100000]"),
    ({"oil.nu40": -1e-4}, "override: oil.nu40 = -0.0001 is outside the allowed range (0, 0.01] m2/s"),
    ({"oil.nu100": 3e-4}, "(oil.nu40 must exceed oil.nu100)"),
    ({"bore": math.inf}, "override: bore = inf is outside the allowed range (0.001, 2] m"),
    ({"cavitation": 3}, "override: cavitation = 3 is outside the allowed range [0, 2]"),
    ({"ring[3].offset": 0.05},
     "override: ring[3].offset = 0.05 is outside the allowed range [0.07296, 1] m"),
    ({"ring[9].width": 1e-3}, "override: unknown parameter 'ring[9].width'"),
])
def test_bad_override_messages(overrides, expected):
    model = load_model(MODELS / "4t50mex_pack4.toml")
    with pytest.raises(ModelFileError) as info:
        apply_overrides(model, overrides)
    assert expected in str(info.value), str(info.value)
