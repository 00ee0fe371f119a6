"""The modelDescription is valid and self-describing; the compliance checks find nothing.

fmpy's validator, fmu-manipulation-toolbox's checkers and this project's own
rules (twin.check) must report no error on any of the three FMUs; the own
rules must catch what they claim to catch (a broken description is flagged);
the GUID is a function of the interface.
"""
from __future__ import annotations

import json
import math
import re
import zipfile
from xml.etree import ElementTree

import pytest
from fmuhelp import Slave, ring_inputs

from fmi_support.interface import Variable, is_float_noise, real_input, real_output
from fmi_support.units import is_unit_string
from fmi_support.xmldesc import interface_guid, utc_timestamp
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



def test_evaporation_variables_are_appended_last(ringpack_fmu):
    """The evaporation parameters and V_evaporated come after the gas network's variables (no earlier value
    reference moves), with their units in the XML."""
    root = _description(ringpack_fmu)
    svs = list(root.iterfind("ModelVariables/ScalarVariable"))
    names = [sv.get("name") for sv in svs]
    tail = ["evaporation.model", "evaporation.mass_transfer_coefficient", "evaporation.molar_mass",
            "evaporation.boiling_point", "evaporation.enthalpy", "V_evaporated"]
    assert names[-len(tail):] == tail
    assert names.index("gas.p_land[3]") == len(names) - len(tail) - 1
    by_name = dict(zip(names, svs))
    assert by_name["evaporation.model"].find("Integer").get("start") == "0"      # off by default
    units = {n: by_name[n].find("Real").get("unit") for n in tail[1:]}
    assert units == {"evaporation.mass_transfer_coefficient": "m/s", "evaporation.molar_mass": "kg/mol",
                     "evaporation.boiling_point": "K", "evaporation.enthalpy": "J/mol", "V_evaporated": "m3"}
    assert by_name["V_evaporated"].get("causality") == "output"
    assert {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")} >= {"kg/mol", "J/mol"}


def _xml_and_manifest(fmu):
    with zipfile.ZipFile(fmu) as zf:
        return zf.read("modelDescription.xml").decode(), json.loads(zf.read("resources/fmu_build.json"))


def test_own_checks_catch_a_broken_description(ringpack_fmu):
    xml, manifest = _xml_and_manifest(ringpack_fmu)
    broken = (xml.replace('unit="Pa"', 'unit="psi"', 1).replace("[K]", "(kelvin)", 1)
              .replace("<InitialUnknowns>", "<InitialUnknowns><Unknown index=\"1\"/>", 1))
    messages = [f.message for f in check_model_description(broken.encode(), manifest=manifest)]
    assert any("'psi'" in m and "not defined" in m for m in messages)
    assert any("does not end with its unit [K]" in m for m in messages)
    assert any("InitialUnknowns" in m for m in messages)
    assert any("GUID" in m for m in messages)                 # a unit is part of the interface
    renamed = xml.replace('name="p_cyl"', 'name="p_cylinder"', 1)
    assert any("GUID" in f.message for f in check_model_description(renamed.encode(), manifest=manifest))


# ---- the rules strict importers trip on: each holds for the three FMUs, and twin check catches its breach


@pytest.fixture(scope="module")
def descriptions(fmus):
    return {name: _xml_and_manifest(path) for name, path in fmus.items()}


def _errors(xml: str, manifest: dict) -> list[str]:
    return [f.message for f in check_model_description(xml.encode(), manifest=manifest)
            if f.severity == "error"]


def _breach(descriptions, name, old, new, expected, count=1):
    """The FMU passes; with ``old`` replaced by ``new`` twin check reports ``expected``."""
    xml, manifest = descriptions[name]
    assert old in xml, old
    assert not any(expected in m for m in _errors(xml, manifest))
    messages = _errors(xml.replace(old, new, count), manifest)
    assert any(expected in m for m in messages), messages


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_outputs_declare_no_direct_feedthrough(descriptions, name):
    root = ElementTree.fromstring(descriptions[name][0])
    unknowns = list(root.iterfind("ModelStructure/Outputs/Unknown"))
    assert unknowns and all(u.get("dependencies") == "" for u in unknowns)
    _breach(descriptions, name, ' dependencies=""', "", "declare no dependencies", count=-1)


def test_rule_outputs_change_only_in_do_step(ringpack_fmu):
    # what dependencies="" declares: setting inputs changes no output until the next doStep
    slave = Slave(ringpack_fmu)
    try:
        assert slave.initialize() == 0
        assert slave.step(0.0, 1e-3, ring_inputs(0, 1e-3)) == 0
        before = slave.outputs()
        slave.set({"p_cyl": 3.0e6, "crank_speed": -5.0, "T_liner_top": 500.0, "q_inj": 1e-6})
        assert slave.outputs() == before
    finally:
        slave.free()


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_default_experiment(descriptions, name):
    node = ElementTree.fromstring(descriptions[name][0]).find("DefaultExperiment")
    start, stop, step = (float(node.get(k)) for k in ("startTime", "stopTime", "stepSize"))
    assert start == 0.0 < step < stop and step * 1e9 == int(step * 1e9)   # exact in integer ns
    _breach(descriptions, name, "<DefaultExperiment ", "<DefaultExperimentX ", "no DefaultExperiment")
    _breach(descriptions, name, f'stepSize="{node.get("stepSize")}"', 'stepSize="0.0"', "is not a run")


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_display_units(descriptions, name):
    root = ElementTree.fromstring(descriptions[name][0])
    displays = {u.get("name"): {d.get("name"): float(d.get("factor")) for d in u.iterfind("DisplayUnit")}
                for u in root.iterfind("UnitDefinitions/Unit")}
    if "rad" in displays:
        assert displays["rad"]["deg"] == pytest.approx(180.0 / math.pi, rel=1e-15)
    if "Pa" in displays:
        assert displays["Pa"]["bar"] == 1e-5
    if "K" in displays:
        node = root.find("UnitDefinitions/Unit[@name='K']/DisplayUnit[@name='degC']")
        assert float(node.get("offset")) == -273.15            # degC = K - 273.15
    reals = {sv.get("name"): next(iter(sv)) for sv in root.iterfind("ModelVariables/ScalarVariable")
             if next(iter(sv)).tag == "Real"}
    for real in reals.values():
        if real.get("unit") in ("rad", "K", "Pa", "m", "m3"):
            assert real.get("displayUnit") in displays[real.get("unit")], real.attrib
    if name == "RingPack":
        assert reals["ring[1].h_min"].get("displayUnit") == reals["liner.h[1]"].get("displayUnit") == "um"
        assert reals["crank_angle"].get("displayUnit") == "deg" and reals["V_liner"].get("displayUnit") == "cm3"
        _breach(descriptions, name, 'displayUnit="um"', "", "names no displayUnit")
    used = re.search(r'displayUnit="([^"]+)"', descriptions[name][0]).group(0)
    _breach(descriptions, name, used, 'displayUnit="psi"', "is not defined for its unit")


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_unit_strings(descriptions, name):
    xml = descriptions[name][0]
    units = set(re.findall(r'<Unit name="([^"]+)"', xml))
    assert all(is_unit_string(u) for u in units) and "-" not in units and "1" in units
    assert not re.search(r'unit="(-|%|g/kWh[^"]*)"', xml)
    _breach(descriptions, name, '<Unit name="1">', '<Unit name="-">', "is not a unit expression")


def test_rule_unit_strings_of_the_lubricator(descriptions):
    root = ElementTree.fromstring(descriptions["Lubricator"][0])
    real = {sv.get("name"): next(iter(sv)) for sv in root.iterfind("ModelVariables/ScalarVariable")}
    assert real["feed_rate"].get("unit") == "g/(kW.h)"
    # sulphur is a mass fraction [1] shown in %: 2.5 % in the model file is 0.025 at the interface
    assert (real["sulphur"].get("unit"), real["sulphur"].get("displayUnit")) == ("1", "%")
    assert float(real["sulphur"].get("start")) == pytest.approx(0.025, rel=1e-15)
    assert float(real["acc_factor"].get("start")) == pytest.approx(26.0, rel=1e-15)   # g/(kW.h) per unit S


def test_sulphur_parameter_in_percent_of_the_model_file(fmus):
    # the same feed rate from the interface's fraction as from the model file's percent
    runs = {}
    for label, params in (("file", {}), ("fmu", {"sulphur": 0.03, "feed_rate_mode": "sulphur"}),
                          ("file_mode", {"feed_rate_mode": "sulphur"})):
        slave = Slave(fmus["Lubricator"])
        try:
            assert slave.initialize(params) == 0, slave.messages
            assert slave.step(0.0, 0.01, {"crank_angle": 0.0, "shaft_power": 1e6, "load": 0.75}) == 0
            runs[label] = slave.get(["feed_rate"])[0]
        finally:
            slave.free()
    assert runs["file_mode"] == pytest.approx(max(0.26 * 2.5, 0.6), rel=1e-12)   # g/kWh, S = 2.5 %
    assert runs["fmu"] == pytest.approx(max(0.26 * 3.0, 0.6), rel=1e-12)         # S = 3 % set as 0.03


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_counts_and_flags_are_integer_or_boolean(descriptions, name):
    root = ElementTree.fromstring(descriptions[name][0])
    kinds = {sv.get("name"): next(iter(sv)).tag for sv in root.iterfind("ModelVariables/ScalarVariable")}
    expected = {"RingPack": {"ring[1].starved": "Boolean", "ring[4].iterations": "Integer"},
                "Engine": {"cycle": "Integer"},
                "Lubricator": {"injections": "Integer", "cycles_per_injection": "Integer"}}[name]
    assert {n: kinds[n] for n in expected} == expected
    first, kind = next(iter(expected.items()))
    xml = descriptions[name][0]
    node = re.search(rf'name="{re.escape(first)}"[^>]*>\s*<{kind}', xml).group(0)
    _breach(descriptions, name, node, node[:-len(kind)] + "Real", "declares it " + kind)


def test_rule_liner_heights_are_calculated_parameters(descriptions, ringpack_fmu):
    root = ElementTree.fromstring(descriptions["RingPack"][0])
    variables = list(root.iterfind("ModelVariables/ScalarVariable"))
    heights = [(i + 1, sv) for i, sv in enumerate(variables) if sv.get("name").startswith("liner.y[")]
    m = len(heights)
    assert m == len([sv for sv in variables if sv.get("name").startswith("liner.h[")]) > 1
    assert all((sv.get("causality"), sv.get("variability")) == ("calculatedParameter", "fixed") for _, sv in heights)
    initial = {u.get("index") for u in root.iterfind("ModelStructure/InitialUnknowns/Unknown")}
    outputs = {u.get("index") for u in root.iterfind("ModelStructure/Outputs/Unknown")}
    assert all(str(i) in initial and str(i) not in outputs for i, _ in heights)
    slave = Slave(ringpack_fmu)     # available after initialisation, unchanged by steps
    try:
        assert slave.initialize() == 0
        y0 = slave.get([f"liner.y[{j}]" for j in range(1, m + 1)])
        for k in range(3):
            assert slave.step(k * 1e-3, 1e-3, ring_inputs(k, 1e-3)) == 0
        assert slave.get([f"liner.y[{j}]" for j in range(1, m + 1)]) == y0 and y0 == sorted(y0)
    finally:
        slave.free()
    _breach(descriptions, "RingPack", 'causality="calculatedParameter"', 'causality="output"',
            "ModelStructure/Outputs lists")


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_generation_date_in_utc_with_z(descriptions, name):
    stamp = ElementTree.fromstring(descriptions[name][0]).get("generationDateAndTime")
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}Z", stamp)
    assert utc_timestamp("2026-12-16T15:12:33+01:00") == "2026-12-16T14:12:33Z"
    _breach(descriptions, name, f'generationDateAndTime="{stamp}"',
            f'generationDateAndTime="{stamp[:-1]}+00:00"', "is not UTC")


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_limits_without_float_noise(descriptions, name):
    xml = descriptions[name][0]
    for key, value in re.findall(r'(min|max|nominal)="([^"]+)"', xml):
        assert not is_float_noise(float(value)), (key, value)
    some = re.search(r'(min)="([^"]+)"', xml)
    _breach(descriptions, name, some.group(0), 'min="0.07296000000000001"', "float noise")


def test_limits_round_outward_and_the_slave_checks_the_written_numbers():
    noisy = 0.07296000000000001           # as in the 4T50ME-X ring limits before
    var = real_input("x", "m", "X", 0.1 * 3, min=noisy, max=0.1 * 3)   # start = max = 0.30000000000000004
    assert (var.min, var.max, var.start) == (0.07296, 0.3, 0.3)
    assert var.out_of_range(0.07296) is None and var.out_of_range(0.3) is None
    assert var.out_of_range(0.30000000000000004) is not None   # the slave checks the numbers it wrote
    exact = real_input("y", "rad", "Y", 0.0, min=-math.pi, max=math.pi)   # 16 digits, but no noise: kept
    assert (exact.min, exact.max) == (-math.pi, math.pi)
    assert is_float_noise(noisy) and not is_float_noise(math.pi) and not is_float_noise(math.radians(10.0))


def test_rule_guid_includes_the_bundled_model_and_the_solver(descriptions, ringpack_fmu, tmp_path):
    xml, manifest = descriptions["RingPack"]
    assert manifest["model_sha256"] and manifest["solver_version"].startswith("ringpack ")
    assert manifest["source_sha256"]
    for key in ("model_sha256", "solver_version", "source_sha256"):
        other = dict(manifest, **{key: "0" * 8})
        assert any("GUID" in m for m in _errors(xml, other)), key
    # another model file with the same N and M: same interface, another GUID
    text = (REPO / "models" / "4t50mex_pack4.toml").read_text(encoding="utf-8")
    wider = tmp_path / "model" / "4t50mex_pack4.toml"
    wider.parent.mkdir()
    wider.write_text(text.replace("bore_mm = 500.0", "bore_mm = 600.0"), encoding="utf-8")
    assert _description(build_fmu(FMUS[0], tmp_path / "out", wider)).get("guid") != _description(
        ringpack_fmu).get("guid")


@pytest.mark.parametrize("name", ["RingPack", "Engine", "Lubricator"])
def test_rule_only_platforms_that_run(fmus, name):
    with zipfile.ZipFile(fmus[name]) as zf:
        platforms = {n.split("/")[1] for n in zf.namelist() if n.startswith("binaries/") and n.count("/") >= 2}
    assert platforms == {"linux64"}
    findings = [f.message for f in run_checks(fmus[name].parent) if f.fmu == fmus[name].name]
    assert not any("platforms" in m for m in findings)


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
