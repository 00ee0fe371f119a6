"""Hand-written modelDescriptions with the twin's interfaces, for tests that need no built FMU.

``fake_descriptions(tmp)`` writes one ``modelDescription.xml`` per FMU (read back
through fmpy, as the real ones are) with the Engine, Lubricator and RingPack
variables the default scenario uses; RingPack has ``rings`` rings and
``liner`` liner samples.
"""
from __future__ import annotations

from pathlib import Path

import fmpy

ENGINE_OUT = ["crank_angle", "crank_speed", "piston_position", "piston_velocity", "piston_acceleration",
              "p_cyl", "p_scav", "T_liner_top", "T_liner_bottom", "shaft_power", "cycle", "load_actual"]
LUB_OUT = ["q_inj", "V_injected", "injections", "feed_rate", "cycles_per_injection", "V_pending", "E_shaft"]
RING_OUT = ["h_min", "h_gap", "h_inlet", "h_cav", "h_out", "x_inlet", "x_cav", "p_max", "W_oil", "W_asp",
            "F_fric_oil", "F_fric_asp", "F_fric", "P_fric", "V_acc", "V_passed", "starved", "regime", "iterations"]
PACK_OUT = ["F_fric", "P_fric", "E_fric", "V_liner", "V_acc_total", "V_under_rings", "V_consumed", "V_drained",
            "V_injected", "V_supplied", "budget_error"]
RP_IN = ["crank_angle", "crank_speed", "p_cyl", "p_scav", "T_liner_top", "T_liner_bottom", "q_inj"]


def interfaces(rings: int = 2, liner: int = 3) -> dict[str, list[tuple[str, str, str, object]]]:
    """{model: [(name, causality, type, start)]}."""
    eng = [("load", "input", "Real", 0.75)] + [(n, "output", "Real", None) for n in ENGINE_OUT]
    eng += [("initial_load", "parameter", "Real", 0.75), ("astern", "parameter", "Boolean", False)]
    lub = [(n, "input", "Real", 0.0) for n in ("crank_angle", "shaft_power", "load")]
    lub += [(n, "output", "Real", None) for n in LUB_OUT] + [("oil_density", "parameter", "Real", 930.0)]
    rp = [(n, "input", "Real", 0.0) for n in RP_IN]
    rp += [(f"ring[{k}].{n}", "output", "Real", None) for k in range(1, rings + 1) for n in RING_OUT]
    rp += [(n, "output", "Real", None) for n in PACK_OUT]
    rp += [(f"liner.{a}[{j}]", "output", "Real", None) for a in ("y", "h") for j in range(1, liner + 1)]
    rp += [("model_file", "parameter", "String", ""), ("nx", "parameter", "Integer", 100),
           ("quill.position", "parameter", "Real", 0.2)]
    rp += [(f"ring[{k}].radius", "parameter", "Real", 0.15) for k in range(1, rings + 1)]
    return {"Engine": eng, "Lubricator": lub, "RingPack": rp}


UNITS = {"crank_angle": "rad", "crank_speed": "rad/s", "p_cyl": "Pa", "p_scav": "Pa", "q_inj": "m3/s"}


def model_description_xml(model: str, variables: list[tuple[str, str, str, object]]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{fake-{model}}}" '
             'generationTool="tests" variableNamingConvention="structured">',
             f'  <CoSimulation modelIdentifier="{model}"/>', "  <UnitDefinitions>"]
    lines += [f'    <Unit name="{u}"/>' for u in sorted(set(UNITS.values()))]
    lines += ["  </UnitDefinitions>", "  <ModelVariables>"]
    outputs = []
    for i, (name, causality, typ, start) in enumerate(variables, start=1):
        variability = ' variability="fixed"' if causality == "parameter" else ""
        unit = f' unit="{UNITS[name]}"' if name in UNITS else ""
        if start is None:
            body = f"<{typ}{unit}/>"
        else:
            value = str(start).lower() if typ == "Boolean" else start
            body = f'<{typ}{unit} start="{value}"/>'
        lines.append(f'    <ScalarVariable name="{name}" valueReference="{i}" causality="{causality}"'
                     f'{variability}>{body}</ScalarVariable>')
        if causality == "output":
            outputs.append(i)
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ["    </Outputs>", "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines)


def fake_descriptions(directory: Path, rings: int = 2, liner: int = 3) -> dict:
    """{instance: fmpy ModelDescription} read from XML files written into ``directory``."""
    out = {}
    for model, variables in interfaces(rings, liner).items():
        path = Path(directory) / f"{model}.xml"
        path.write_text(model_description_xml(model, variables))
        out[model] = fmpy.read_model_description(str(path))
    return out
