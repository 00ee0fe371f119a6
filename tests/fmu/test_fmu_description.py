"""The modelDescription is valid and self-describing; the compliance checks find nothing.

fmpy's validator, fmu-manipulation-toolbox's checkers and this project's own
rules (twin.check) must report no error on any of the three FMUs; the own
rules must catch what they claim to catch (a broken description is flagged);
the GUID is a function of the interface.
"""
from __future__ import annotations

import zipfile
from xml.etree import ElementTree

import pytest

from fmi_support.interface import Variable, real_input, real_output
from fmi_support.xmldesc import interface_guid
from twin.build import REPO, FMUS, build_fmu
from twin.check import check_model_description, run_checks


@pytest.fixture(scope="module")
def findings(fmus):
    return run_checks(next(iter(fmus.values())).parent)


def test_no_errors_from_any_checker(findings):
    errors = [str(f) for f in findings if f.severity == "error"]
    assert errors == []
    # what remains are warnings about variables that have no natural bound (continuous crank angle)
    assert all("crank_angle has no min" in f.message or "shaft_power has no max" in f.message
               for f in findings)


def _description(fmu) -> ElementTree.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ElementTree.fromstring(zf.read("modelDescription.xml"))


def test_ringpack_interface_names_units_and_ranges(ringpack_fmu):
    root = _description(ringpack_fmu)
    variables = {sv.get("name"): sv for sv in root.iterfind("ModelVariables/ScalarVariable")}
    for name in ("crank_angle", "crank_speed", "p_cyl", "p_scav", "T_liner_top", "T_liner_bottom", "q_inj",
                 "p_land[3]", "model_file", "bore", "ring[4].p_spring", "oil.eta_fixed", "roughness.sigma",
                 "quill.position", "nx", "max_step_angle", "cavitation", "thesis_mode",
                 "ring[1].h_min", "ring[4].iterations", "F_fric", "budget_error", "liner.y[460]", "liner.h[1]"):
        assert name in variables, name
    assert "ring[5].h_min" not in variables and "liner.h[461]" not in variables   # N = 4, M = 460
    p_cyl = variables["p_cyl"].find("Real")
    assert (p_cyl.get("unit"), p_cyl.get("min")) == ("Pa", "0.0")
    assert variables["nx"].find("Integer") is not None and variables["thesis_mode"].find("Boolean") is not None
    assert variables["T_liner_top"].get("description").endswith("[K]")
    assert {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")} >= {"m", "Pa", "K", "rad/s", "m3/s"}
    cosim = root.find("CoSimulation")
    assert cosim.get("canGetAndSetFMUstate") == cosim.get("canSerializeFMUstate") == "true"


def test_own_checks_catch_a_broken_description(ringpack_fmu):
    with zipfile.ZipFile(ringpack_fmu) as zf:
        xml = zf.read("modelDescription.xml").decode()
    broken = (xml.replace('unit="Pa"', 'unit="psi"', 1).replace("[K]", "(kelvin)", 1)
              .replace("<InitialUnknowns>", "<InitialUnknowns><Unknown index=\"1\"/>", 1))
    messages = [f.message for f in check_model_description(broken.encode())]
    assert any("'psi'" in m and "not defined" in m for m in messages)
    assert any("does not end with its unit [K]" in m for m in messages)
    assert any("InitialUnknowns" in m for m in messages)
    assert any("GUID" in m for m in messages)                 # a unit is part of the interface
    renamed = xml.replace('name="p_cyl"', 'name="p_cylinder"', 1)
    assert any("GUID" in f.message for f in check_model_description(renamed.encode()))


def test_guid_follows_the_interface(ringpack_fmu, tmp_path):
    a = (real_input("u", "m", "Input", 0.0), real_output("y", "m", "Output"))
    b = (real_input("u", "m", "Input", 1.0, 0.0, 2.0), real_output("y", "m", "Output, re-worded"))
    c = (real_input("u", "m", "Input", 0.0), Variable("y", "output", "Real", "Pa", "Output"))
    assert interface_guid("X", a) == interface_guid("X", b)     # start, range, text: same interface
    assert interface_guid("X", a) != interface_guid("X", c)     # a unit changed
    assert interface_guid("X", a) != interface_guid("Y", a)
    two_ring = build_fmu(FMUS[0], tmp_path, REPO / "models" / "4t50mex_2ring.toml")
    assert _description(two_ring).get("guid") != _description(ringpack_fmu).get("guid")
    again = build_fmu(FMUS[0], tmp_path / "again")
    assert _description(again).get("guid") == _description(ringpack_fmu).get("guid")
