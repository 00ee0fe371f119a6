"""SSP export: the SystemStructure.ssd as data, and the archive run by libcosim against the fmpy master."""
from __future__ import annotations

import zipfile
from xml.etree import ElementTree

import numpy as np
from fmpy.ssp.ssd import read_ssd

from twinscenarios import DEFAULT, write_scenario
from twinfakes import fake_descriptions
from twin.master import Master
from twin.observers import MemoryObserver
from twin.scenario import VarRef, load_scenario
from twin.ssp import run_libcosim, ssd_xml, write_ssp
from twin.system import resolve

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}


def test_ssd_lists_components_connectors_parameters_and_connections(tmp_path):
    scenario = load_scenario(DEFAULT)
    system = resolve(scenario, fake_descriptions(tmp_path))
    text = ssd_xml(system, step_ns=2_500_000, stop_s=3.0)
    archive = tmp_path / "only_ssd.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
    read_ssd(str(archive), validate=True)              # the SSP 1.0 XML schema (fmpy ships it)
    root = ElementTree.fromstring(text)
    assert root.get("version") == "1.0" and root.get("name") == "default"
    comps = {c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
    assert set(comps) == {"Engine", "Lubricator", "RingPack"}
    assert comps["RingPack"].get("source") == "resources/RingPack.fmu"
    kinds = {c.get("name"): c.get("kind") for c in comps["RingPack"].iterfind("ssd:Connectors/ssd:Connector", NS)}
    assert kinds["q_inj"] == "input" and kinds["ring[2].h_min"] == "output" and kinds["liner.h[3]"] == "output"
    params = {p.get("name"): p[0] for p in comps["Engine"].iterfind(".//ssv:Parameter", NS)}
    assert params["initial_load"].get("value") == "0.75"
    assert params["load"].get("value") == "0.75"            # the load profile's initial value
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)}
    assert ("Lubricator", "q_inj", "RingPack", "q_inj") in conns and len(conns) == 9
    algo = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(algo.get("baseStepSize")) == 2.5e-3
    units = {u.get("name"): u.find("ssc:BaseUnit", NS).attrib for u in root.iterfind("ssd:Units/ssc:Unit", NS)}
    assert units["Pa"] == {"kg": "1", "m": "-1", "s": "-2"}


def test_libcosim_runs_the_archive_like_the_jacobi_master(tmp_path, fmu_dir):
    """Same FMUs, same calls in the same order: Jacobi master and libcosim agree to 1e-12."""
    path = write_scenario(tmp_path, fmu_dir, name="ssp", cycles=0.6, step_deg=6.0, change_at=0.3,
                          algorithm="jacobi")
    system = resolve(load_scenario(path))
    values, step_ns = Master(system).initial_state()
    archive = write_ssp(system, tmp_path / "twin.ssp", step_ns, stop_s=1.0)
    with zipfile.ZipFile(archive) as zf:
        assert {"SystemStructure.ssd", "resources/RingPack.fmu", "resources/twin_load_profile.json"} <= set(zf.namelist())
    names = {inst: [v.name for v in info.outputs() if v.type == "Real"] for inst, info in system.fmus.items()}
    memory = MemoryObserver([VarRef(i, n) for i, ns in names.items() for n in ns])
    result = Master(system, [memory]).run()
    theirs = run_libcosim(system, archive, step_ns, result.steps, names,
                          theta0=values[str(system.scenario.run.crank_angle)])
    loads = memory.series("load")[1]
    assert loads[0] == 0.75 and loads[-1] == 0.5               # the load step happened inside the run
    # the DefaultExperiment's stop time: the engine alone stepped to the end stops where the run stops
    # (after a load step the speed changes, so an estimate from the initial speed is off)
    assert Master(system).end_ns() == system.scenario.run.start_ns + result.steps * step_ns
    for inst, ns in names.items():
        a = np.array(theirs[inst])
        b = np.array([memory.series(f"{inst}.{n}")[1][1:] for n in ns]).T
        assert a.shape == b.shape == (result.steps, len(ns))
        scale = np.maximum(np.abs(b).max(axis=0), 1e-300)
        assert np.max(np.abs(a - b) / scale) <= 1e-12, inst
