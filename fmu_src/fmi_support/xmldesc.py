"""Complete the modelDescription that pythonfmu 0.7.0 writes.

pythonfmu writes names, causalities and start values only.  :func:`complete`
adds what a self-describing FMI 2.0 co-simulation FMU needs, all taken from the
interface listing: ``<UnitDefinitions>``, a ``unit`` on every Real, ``min``/
``max``/``nominal``, descriptions ending with the unit, the variabilities,
``<ModelStructure>`` with ``<Outputs>`` and ``<InitialUnknowns>``, the FMU-state
capability flags, and a GUID derived from the interface (:func:`interface_guid`),
so it changes exactly when the interface does.

References
----------
FMI 2.0.4 standard, §2.2 (schema of modelDescription.xml), §2.2.8 (ModelStructure).
"""
from __future__ import annotations

import uuid
from xml.etree.ElementTree import Element, SubElement

from .interface import Variable
from .units import unit_definitions

__all__ = ["complete", "interface_guid", "GUID_NAMESPACE"]

#: Namespace of the name-based (version 5) GUIDs of this project's FMUs.
GUID_NAMESPACE = uuid.UUID("6f1c3a52-7d7e-4c55-9d0b-2b8f0e6a4d11")

#: CoSimulation capability flags this project's slaves implement.
COSIMULATION_FLAGS = {
    "canHandleVariableCommunicationStepSize": "true",
    "canInterpolateInputs": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canGetAndSetFMUstate": "true",
    "canSerializeFMUstate": "true",
    "canNotUseMemoryManagementFunctions": "true",
}


def interface_guid(model_identifier: str, variables: tuple[Variable, ...]) -> str:
    """GUID that identifies the interface: same listing, same GUID; any change, new GUID.

    Parameters
    ----------
    model_identifier : str
        FMI model identifier (``RingPack``).
    variables : tuple of Variable
        The interface in value-reference order.

    Notes
    -----
    ``uuid5(namespace, text)`` of a canonical text with, per variable, the
    value reference, name, type, causality, variability and unit.  Start values
    and ranges are left out: they change with the bundled model, not the interface.
    """
    lines = [model_identifier] + [
        f"{vr}|{v.name}|{v.type}|{v.causality}|{v.fmi_variability}|{v.unit}"
        for vr, v in enumerate(variables)]
    return "{" + str(uuid.uuid5(GUID_NAMESPACE, "\n".join(lines))) + "}"


def _fmt(x: float) -> str:
    return repr(float(x))


def _complete_variable(node: Element, v: Variable) -> None:
    node.set("description", v.text)
    node.set("variability", v.fmi_variability)
    node.attrib.pop("initial", None)
    typed = node.find(v.type)
    if typed is None:
        raise ValueError(f"pythonfmu wrote variable {v.name!r} without a <{v.type}> element")
    if v.type == "Real":
        typed.set("unit", v.unit)
        for key in ("min", "max", "nominal"):
            value = getattr(v, key)
            if value is not None:
                typed.set(key, _fmt(value))
        if v.start is not None:
            typed.set("start", _fmt(float(v.start)))
    elif v.type == "Integer":
        for key in ("min", "max"):
            value = getattr(v, key)
            if value is not None:
                typed.set(key, str(int(value)))


def complete(root: Element, variables: tuple[Variable, ...], guid: str) -> Element:
    """Add units, ranges, descriptions, ModelStructure and the GUID to pythonfmu's XML.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        ``<fmiModelDescription>`` as returned by ``Fmi2Slave.to_xml``; changed in place.
    variables : tuple of Variable
        The interface, in value-reference order (as registered).
    guid : str
        GUID to write (see :func:`interface_guid`).

    Returns
    -------
    xml.etree.ElementTree.Element
        ``root``.
    """
    root.set("guid", guid)
    cosim = root.find("CoSimulation")
    for key, value in COSIMULATION_FLAGS.items():
        cosim.set(key, value)

    model_variables = root.find("ModelVariables")
    nodes = list(model_variables)
    if len(nodes) != len(variables):
        raise ValueError(f"pythonfmu wrote {len(nodes)} variables, the interface lists {len(variables)}")
    for node, v in zip(nodes, variables):
        if node.get("name") != v.name:
            raise ValueError(f"variable order differs: {node.get('name')!r} vs {v.name!r}")
        _complete_variable(node, v)

    units = unit_definitions(v.unit for v in variables if v.type == "Real")
    position = list(root).index(cosim) + 1
    root.insert(position, units)

    old = root.find("ModelStructure")
    if old is not None:
        root.remove(old)
    structure = SubElement(root, "ModelStructure")
    outputs = [str(i + 1) for i, v in enumerate(variables) if v.causality == "output"]
    if outputs:
        out_node = SubElement(structure, "Outputs")
        init_node = Element("InitialUnknowns")
        for index in outputs:
            SubElement(out_node, "Unknown", {"index": index})
            SubElement(init_node, "Unknown", {"index": index})
        structure.append(init_node)
    return root
