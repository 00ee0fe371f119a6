"""The scenario checked against the built FMUs: a resolved, ready-to-run system.

:func:`resolve` reads each FMU's ``modelDescription.xml`` (through
``fmpy.read_model_description``) and checks every name the scenario uses:
connection ends (an output or the load profile into an input of the same
type), parameters (a variable of causality ``parameter``), logged variables
and the summary's variables. It expands the channel templates (``{k}`` over
the rings, ``[*]`` over array elements). Errors name the scenario file and the
key, and list what the FMU does offer.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .errors import ScenarioError
from .scenario import ChannelSpec, Connection, Scenario, VarRef

__all__ = ["Variable", "FmuInfo", "Field", "Channel", "System", "resolve", "read_fmu_info"]

_TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU, as its modelDescription declares it."""

    name: str
    vr: int
    type: str          # Real | Integer | Boolean | String
    causality: str     # input | output | parameter | calculatedParameter | local | independent
    variability: str
    unit: str
    description: str
    start: object


@dataclass(frozen=True)
class FmuInfo:
    """What the twin needs from one FMU's modelDescription."""

    instance: str
    path: Path
    guid: str
    model_name: str
    generation_tool: str
    generation_date: str
    model_identifier: str
    variables: dict[str, Variable]

    def outputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "output"]

    def inputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "input"]

    def parameters(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "parameter"]


@dataclass(frozen=True)
class Field:
    """One field of a channel's JSON message: a scalar, or an array of scalars."""

    name: str
    variables: tuple[str, ...]   # one name for a scalar, the elements for an array
    is_array: bool
    type: str
    unit: str
    description: str


@dataclass(frozen=True)
class Channel:
    """One expanded MCAP topic."""

    topic: str
    instance: str
    fields: tuple[Field, ...]
    every: int


@dataclass(frozen=True)
class System:
    """A scenario whose every name has been found in the FMUs."""

    scenario: Scenario
    fmus: dict[str, FmuInfo]
    connections: tuple[Connection, ...]
    channels: tuple[Channel, ...]
    rings: tuple[int, ...]

    def variable(self, ref: VarRef) -> Variable:
        return self.fmus[ref.instance].variables[ref.variable]


def read_fmu_info(instance: str, path: Path, description=None) -> FmuInfo:
    """Read an FMU's modelDescription into an :class:`FmuInfo`.

    Parameters
    ----------
    instance : str
        Instance name in the scenario.
    path : Path
        The ``.fmu`` (or an extracted folder or a ``modelDescription.xml``).
    description : fmpy.model_description.ModelDescription, optional
        Already-read description (tests pass fakes); read from ``path`` if None.
    """
    if description is None:
        import fmpy

        description = fmpy.read_model_description(str(path))
    variables = {}
    for v in description.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        variables[v.name] = Variable(
            name=v.name, vr=int(v.valueReference), type=str(v.type), causality=str(v.causality),
            variability=str(v.variability), unit=unit, description=v.description or "", start=v.start)
    return FmuInfo(instance=instance, path=Path(path), guid=description.guid,
                   model_name=description.modelName, generation_tool=description.generationTool or "",
                   generation_date=description.generationDateAndTime or "",
                   model_identifier=(description.coSimulation.modelIdentifier
                                     if description.coSimulation is not None else description.modelName),
                   variables=variables)


def _close_names(name: str, names: list[str], limit: int = 8) -> str:
    import difflib

    close = difflib.get_close_matches(name, names, n=limit, cutoff=0.5)
    return ", ".join(close) if close else ", ".join(sorted(names)[:limit]) + (" ..." if len(names) > limit else "")


def _lookup(scenario: Scenario, fmus: dict[str, FmuInfo], key: str, ref: VarRef,
            causalities: tuple[str, ...]) -> Variable:
    info = fmus[ref.instance]
    var = info.variables.get(ref.variable)
    wanted = [v.name for v in info.variables.values() if v.causality in causalities]
    if var is None:
        raise ScenarioError(f"{scenario.file}: key '{key}': {info.path.name} has no variable "
                            f"{ref.variable!r} (closest {'/'.join(causalities)}s: "
                            f"{_close_names(ref.variable, wanted)})")
    if var.causality not in causalities:
        raise ScenarioError(f"{scenario.file}: key '{key}': {ref} is a {var.causality}, "
                            f"expected {' or '.join(causalities)}")
    return var


def _check_connections(scenario: Scenario, fmus: dict[str, FmuInfo]) -> None:
    for conn in scenario.connections:
        target = _lookup(scenario, fmus, conn.key, conn.target, ("input",))
        if conn.source is None:
            if target.type != "Real":
                raise ScenarioError(f"{scenario.file}: key '{conn.key}': the load profile is Real, "
                                    f"{conn.target} is {target.type}")
            continue
        source = _lookup(scenario, fmus, conn.key.rsplit(".", 1)[0] + ".from", conn.source, ("output",))
        if source.type != target.type:
            raise ScenarioError(f"{scenario.file}: key '{conn.key}': {conn.source} is {source.type} "
                                f"but {conn.target} is {target.type}")


def _check_parameters(scenario: Scenario, fmus: dict[str, FmuInfo]) -> None:
    connected = {c.target for c in scenario.connections}
    for spec in scenario.fmus:
        for name, value in spec.parameters:
            key = f"{spec.key}.parameters.{name}"
            var = _lookup(scenario, fmus, key, VarRef(spec.name, name), ("parameter", "input"))
            if VarRef(spec.name, name) in connected:
                raise ScenarioError(f"{scenario.file}: key '{key}': {spec.name}.{name} is a connected "
                                    "input; its value comes from the connection")
            ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
                  "Integer": isinstance(value, int) and not isinstance(value, bool),
                  "Boolean": isinstance(value, bool),
                  "String": isinstance(value, str)}.get(var.type, False)
            if not ok:
                raise ScenarioError(f"{scenario.file}: key '{key}': {spec.name}.{name} is "
                                    f"{var.type}, got {value!r}")


def _ring_indices(info: FmuInfo, template: str) -> tuple[int, ...]:
    pattern = re.compile("^" + re.escape(template).replace(r"\{k\}", r"(\d+)") + "$")
    found = sorted({int(m.group(1)) for name in info.variables for m in [pattern.match(name)] if m})
    return tuple(found)


def _array_elements(info: FmuInfo, template: str) -> tuple[str, ...]:
    pattern = re.compile("^" + re.escape(template).replace(r"\[\*\]", r"\[(\d+)\]") + "$")
    found = sorted((int(m.group(1)), name) for name in info.variables for m in [pattern.match(name)] if m)
    return tuple(name for _, name in found)


def _field(scenario: Scenario, info: FmuInfo, key: str, name: str, variables: tuple[str, ...],
           is_array: bool) -> Field:
    var = None
    for vname in variables:
        var = _lookup(scenario, {info.instance: info}, key, VarRef(info.instance, vname),
                      ("output", "input", "parameter", "calculatedParameter", "local"))
        if var.type not in ("Real", "Integer", "Boolean"):
            raise ScenarioError(f"{scenario.file}: key '{key}': {info.instance}.{vname} is {var.type}; "
                                "only numbers and booleans can be recorded")
    return Field(name=name, variables=variables, is_array=is_array, type=var.type, unit=var.unit,
                 description=var.description)


def _expand_channel(scenario: Scenario, info: FmuInfo, spec: ChannelSpec) -> list[Channel]:
    first = (spec.variables or tuple(t for _, t in spec.arrays))[0]
    rings = _ring_indices(info, first) if "{k}" in spec.topic else (None,)
    if not rings:
        raise ScenarioError(f"{scenario.file}: key '{spec.key}.variables': {info.path.name} has no "
                            f"variable matching {first!r} for any ring k")
    channels = []
    for k in rings:
        def sub(text: str) -> str:
            return text if k is None else text.replace("{k}", str(k))
        fields = []
        for template in spec.variables:
            vname = sub(template)
            fname = re.sub(r"^.*\[\{k\}\]\.", "", template) if k is not None else template
            fields.append(_field(scenario, info, f"{spec.key}.variables", fname, (vname,), False))
        for fname, template in spec.arrays:
            elements = _array_elements(info, sub(template))
            if not elements:
                raise ScenarioError(f"{scenario.file}: key '{spec.key}.arrays.{fname}': "
                                    f"{info.path.name} has no variables matching {sub(template)!r}")
            fields.append(_field(scenario, info, f"{spec.key}.arrays.{fname}", fname, elements, True))
        channels.append(Channel(topic=sub(spec.topic), instance=spec.instance, fields=tuple(fields),
                                every=spec.every))
    return channels


def _check_summary(scenario: Scenario, fmus: dict[str, FmuInfo], rings: tuple[int, ...]) -> None:
    from .cycles import summary_variables

    for key, ref in summary_variables(scenario.summary, scenario.run, rings):
        _lookup(scenario, fmus, key, ref, ("output",))
    if scenario.summary.oil_density_from is not None:
        _lookup(scenario, fmus, "summary.oil_density_from", scenario.summary.oil_density_from,
                ("parameter", "calculatedParameter", "output"))


def resolve(scenario: Scenario, descriptions: dict | None = None) -> System:
    """Check ``scenario`` against its FMUs and expand its channels.

    Parameters
    ----------
    scenario : Scenario
        From :func:`twin.scenario.load_scenario`.
    descriptions : dict, optional
        ``{instance: ModelDescription}`` to use instead of reading the FMU files.

    Raises
    ------
    ScenarioError
        An FMU file is missing, or a name does not exist / has the wrong
        causality or type; the message names the scenario file and the key.
    """
    fmus = {}
    for spec in scenario.fmus:
        given = (descriptions or {}).get(spec.name)
        if given is None and not spec.path.is_file():
            raise ScenarioError(f"{scenario.file}: key '{spec.key}.file': FMU {spec.path} not found "
                                f"(build it with `twin build`, or pass --fmu-dir)")
        try:
            fmus[spec.name] = read_fmu_info(spec.name, spec.path, given)
        except ScenarioError:
            raise
        except Exception as exc:  # fmpy raises plain exceptions on a broken FMU
            raise ScenarioError(f"{scenario.file}: key '{spec.key}.file': cannot read "
                                f"modelDescription of {spec.path}: {exc}") from None
    _check_connections(scenario, fmus)
    _check_parameters(scenario, fmus)
    for ref, key in ((scenario.run.crank_angle, "run.crank_angle"), (scenario.run.crank_speed, "run.crank_speed")):
        _lookup(scenario, fmus, key, ref, ("output",))
    channels = []
    for spec in scenario.channels:
        channels.extend(_expand_channel(scenario, fmus[spec.instance], spec))
    rp = fmus[scenario.summary.ringpack]
    rings = _ring_indices(rp, "ring[{k}].h_min")
    _check_summary(scenario, fmus, rings)
    return System(scenario=scenario, fmus=fmus, connections=scenario.connections,
                  channels=tuple(channels), rings=rings)

