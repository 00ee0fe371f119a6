"""Complete the modelDescription that pythonfmu 0.7.0 writes.

pythonfmu writes names, causalities and start values only.  :func:`complete`
adds what a self-describing FMI 2.0 co-simulation FMU needs, all taken from the
interface listing: ``<UnitDefinitions>`` with display units, a ``unit`` (and a
``displayUnit`` where one fits) on every Real, ``min``/``max``/``nominal``,
descriptions ending with the unit, the variabilities, a ``<DefaultExperiment>``,
``<ModelStructure>`` with ``<Outputs>`` (``dependencies=""``: no output depends
directly on an input, outputs change only in ``fmi2DoStep``) and
``<InitialUnknowns>`` (outputs and calculated parameters), the FMU-state
capability flags, ``generationDateAndTime`` in UTC with ``Z``, and a GUID
derived from the interface, the bundled model and the solver version
(:func:`interface_guid`), so a saved FMU state or a cache from another build is
never taken for this one's.

References
----------
FMI 2.0.4 standard, §2.2 (schema of modelDescription.xml), §2.2.1 (date and
time: ``xs:dateTime``, "Z" for UTC), §2.2.5 (DefaultExperiment), §2.2.8
(ModelStructure: ``dependencies``).
"""
from __future__ import annotations

import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
from xml.etree.ElementTree import Element, SubElement

from .interface import Variable
from .units import unit_definitions

__all__ = ["complete", "interface_guid", "build_identity", "utc_timestamp", "Experiment",
           "GUID_NAMESPACE"]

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


@dataclass(frozen=True)
class Experiment:
    """``<DefaultExperiment>``: the run a tool starts with. [s]"""

    start_time: float = 0.0
    stop_time: float = 1.0
    step_size: float = 2.0 ** -9


def build_identity(manifest: dict | None) -> str:
    """The part of the GUID that names the build: bundled model and solver version.

    Parameters
    ----------
    manifest : dict or None
        ``resources/fmu_build.json`` (keys ``model_sha256``, ``solver_version``,
        ``source_sha256``, written by ``twin build``); None or missing keys give "".
    """
    if not manifest:
        return ""
    return "\n".join(f"{key}={manifest.get(key, '')}"
                     for key in ("model_sha256", "solver_version", "source_sha256"))


def interface_guid(model_identifier: str, variables: tuple[Variable, ...], build: str = "") -> str:
    """GUID of the interface and the build: same listing and build, same GUID; any change, new GUID.

    Parameters
    ----------
    model_identifier : str
        FMI model identifier (``RingPack``).
    variables : tuple of Variable
        The interface in value-reference order.
    build : str
        :func:`build_identity` of the FMU (content hash of the bundled model, solver
        version and content hash of the bundled solver sources).

    Notes
    -----
    ``uuid5(namespace, text)`` of a canonical text with, per variable, the
    value reference, name, type, causality, variability and unit, followed by
    ``build``.  Start values and ranges are not listed: they come from the
    bundled model, whose content hash is part of ``build``.
    """
    lines = [model_identifier] + [
        f"{vr}|{v.name}|{v.type}|{v.causality}|{v.fmi_variability}|{v.unit}"
        for vr, v in enumerate(variables)]
    if build:
        lines.append(build)
    return "{" + str(uuid.uuid5(GUID_NAMESPACE, "\n".join(lines))) + "}"


def utc_timestamp(text: str | None = None) -> str:
    """``generationDateAndTime`` in UTC with a ``Z``: ``2026-12-16T14:12:33Z``.

    Parameters
    ----------
    text : str or None
        An ISO 8601 date and time (pythonfmu writes ``...+00:00``); None = now.
    """
    moment = datetime.now(timezone.utc) if not text else datetime.fromisoformat(text)
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone.utc)
    return moment.astimezone(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _fmt(x: float) -> str:
    return repr(float(x))


def _complete_variable(node: Element, v: Variable) -> None:
    node.set("description", v.text)
    node.set("causality", v.causality)
    node.set("variability", v.fmi_variability)
    node.attrib.pop("initial", None)
    typed = node.find(v.type)
    if typed is None:
        raise ValueError(f"pythonfmu wrote variable {v.name!r} without a <{v.type}> element")
    if v.start is None:
        typed.attrib.pop("start", None)
    if v.type == "Real":
        typed.set("unit", v.unit)
        if v.display_unit is not None:
            typed.set("displayUnit", v.display_unit)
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


def complete(root: Element, variables: tuple[Variable, ...], guid: str,
             experiment: Experiment | None = None) -> Element:
    """Add units, ranges, descriptions, ModelStructure, DefaultExperiment and the GUID to pythonfmu's XML.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        ``<fmiModelDescription>`` as returned by ``Fmi2Slave.to_xml``; changed in place.
    variables : tuple of Variable
        The interface, in value-reference order (as registered).
    guid : str
        GUID to write (see :func:`interface_guid`).
    experiment : Experiment or None
        ``<DefaultExperiment>`` to write (replaces pythonfmu's, if any).

    Returns
    -------
    xml.etree.ElementTree.Element
        ``root``.
    """
    root.set("guid", guid)
    root.set("generationDateAndTime", utc_timestamp(root.get("generationDateAndTime")))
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

    old = root.find("DefaultExperiment")
    if old is not None:
        root.remove(old)
    if experiment is not None:
        node = Element("DefaultExperiment", {"startTime": repr(float(experiment.start_time)),
                                             "stopTime": repr(float(experiment.stop_time)),
                                             "stepSize": repr(float(experiment.step_size))})
        root.insert(list(root).index(model_variables), node)

    old = root.find("ModelStructure")
    if old is not None:
        root.remove(old)
    structure = SubElement(root, "ModelStructure")
    outputs = [str(i + 1) for i, v in enumerate(variables) if v.causality == "output"]
    initial = [str(i + 1) for i, v in enumerate(variables)
               if v.causality in ("output", "calculatedParameter")]
    if outputs:
        out_node = SubElement(structure, "Outputs")
        for index in outputs:   # outputs change only in doStep: no direct feedthrough from inputs
            SubElement(out_node, "Unknown", {"index": index, "dependencies": ""})
    if initial:
        init_node = SubElement(structure, "InitialUnknowns")
        for index in initial:   # no dependencies attribute: they depend on the parameters
            SubElement(init_node, "Unknown", {"index": index})
    return root
