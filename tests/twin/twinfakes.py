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


def interfaces(rings: int = 2, liner: int = 3, liner_fixed: bool = False, newer: bool = False,
               gap: bool = True) -> dict[str, list[tuple[str, str, str, object]]]:
    """{model: [(name, causality, type, start)]}.

    ``liner_fixed``: the liner heights are calculated parameters (read once), not outputs.
    ``newer``: RingPack as issue 9 may change it: ``starved`` Boolean, ``iterations`` and ``regime`` Integer.
    ``gap``: RingPack has ``ring[k].h_gap`` (False: an older build without it).
    """
    eng = [("load", "input", "Real", 0.75)] + [(n, "output", "Real", None) for n in ENGINE_OUT]
    eng += [("initial_load", "parameter", "Real", 0.75), ("astern", "parameter", "Boolean", False)]
    lub = [(n, "input", "Real", 0.0) for n in ("crank_angle", "shaft_power", "load")]
    lub += [(n, "output", "Real", None) for n in LUB_OUT] + [("oil_density", "parameter", "Real", 930.0)]
    rp = [(n, "input", "Real", 0.0) for n in RP_IN]
    types = {"starved": "Boolean", "iterations": "Integer", "regime": "Integer"} if newer else {}
    ring_out = [n for n in RING_OUT if gap or n != "h_gap"]
    rp += [(f"ring[{k}].{n}", "output", types.get(n, "Real"), None) for k in range(1, rings + 1) for n in ring_out]
    rp += [(n, "output", "Real", None) for n in PACK_OUT]
    rp += [(f"liner.y[{j}]", "calculatedParameter" if liner_fixed else "output", "Real", None)
           for j in range(1, liner + 1)]
    rp += [(f"liner.h[{j}]", "output", "Real", None) for j in range(1, liner + 1)]
    rp += [("model_file", "parameter", "String", ""), ("nx", "parameter", "Integer", 100),
           ("quill.position", "parameter", "Real", 0.2)]
    rp += [(f"ring[{k}].radius", "parameter", "Real", 0.15) for k in range(1, rings + 1)]
    return {"Engine": eng, "Lubricator": lub, "RingPack": rp}


UNITS = {"crank_angle": "rad", "crank_speed": "rad/s", "p_cyl": "Pa", "p_scav": "Pa", "q_inj": "m3/s",
         "V_passed": "m3", "V_supplied": "m3",
         "h_min": "m", "h_gap": "m", "h_inlet": "m", "h_cav": "m", "h_out": "m", "x_inlet": "m", "x_cav": "m",
         "F_fric": "N", "P_fric": "W", "E_fric": "J", "y": "m", "h": "m", "position": "1", "radius": "m"}
RANGES = {"initial_load": (0.0, 1.1), "load": (0.0, 1.1), "nx": (10, 100000), "quill.position": (0.0, 1.0)}


def _unit(name: str) -> str:
    base = name.rsplit(".", 1)[-1].split("[")[0]
    return UNITS.get(base, "")


def _description(name: str) -> str:
    """Like the real FMUs': the text, then the unit in brackets."""
    unit = _unit(name) or "-"
    if name.startswith("liner.y["):
        return f"Height of liner sample {name[8:-1]} below TDC [{unit}]"
    if name.startswith("liner.h["):
        return f"Liner oil film thickness at liner.y[{name[8:-1]}] [{unit}]"
    return f"{name.replace('_', ' ')} [{unit}]"


def model_description_xml(model: str, variables: list[tuple[str, str, str, object]]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{fake-{model}}}" '
             'generationTool="tests" variableNamingConvention="structured">',
             f'  <CoSimulation modelIdentifier="{model}"/>', "  <UnitDefinitions>"]
    lines += [f'    <Unit name="{u}"/>' for u in sorted(set(UNITS.values()))]
    lines += ["  </UnitDefinitions>", "  <ModelVariables>"]
    outputs = []
    for i, (name, causality, typ, start) in enumerate(variables, start=1):
        variability = {"parameter": ' variability="fixed"',
                       "calculatedParameter": ' variability="fixed" initial="calculated"'}.get(causality, "")
        if typ == "Integer" and causality == "output":
            variability = ' variability="discrete"'
        if typ == "Boolean" and causality == "output":
            variability = ' variability="discrete"'
        unit = f' unit="{_unit(name)}"' if _unit(name) and typ == "Real" else ""
        lo, hi = RANGES.get(name, (None, None))
        bounds = "" if lo is None else f' min="{lo}" max="{hi}"'
        if start is None:
            body = f"<{typ}{unit}{bounds}/>"
        else:
            value = str(start).lower() if typ == "Boolean" else start
            body = f'<{typ}{unit}{bounds} start="{value}"/>'
        lines.append(f'    <ScalarVariable name="{name}" valueReference="{i}" causality="{causality}"'
                     f'{variability} description="{_description(name)}">{body}</ScalarVariable>')
        if causality == "output":
            outputs.append(i)
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i}"/>' for i in outputs]
    lines += ["    </Outputs>", "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines)


def fake_descriptions(directory: Path, rings: int = 2, liner: int = 3, liner_fixed: bool = False,
                      newer: bool = False, gap: bool = True) -> dict:
    """{instance: fmpy ModelDescription} read from XML files written into ``directory`` (see :func:`interfaces`)."""
    out = {}
    for model, variables in interfaces(rings, liner, liner_fixed, newer, gap).items():
        path = Path(directory) / f"{model}.xml"
        path.write_text(model_description_xml(model, variables))
        out[model] = fmpy.read_model_description(str(path))
    return out
