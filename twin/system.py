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

import math
import re
from dataclasses import dataclass
from pathlib import Path

from .errors import ScenarioError
from .scenario import ChannelSpec, Connection, GridSpec, Scenario, VarRef

__all__ = ["Variable", "FmuInfo", "Field", "Channel", "System", "resolve", "read_fmu_info", "file_problem",
           "fmu_archive_problem",
           "array_description"]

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
    min: float | None = None
    max: float | None = None

    @property
    def fixed(self) -> bool:
        """Whether the value cannot change during a run (a parameter, or a constant).

        The twin sets no parameter during a run, so a ``tunable`` one is fixed too.
        """
        return self.causality in ("parameter", "calculatedParameter") or self.variability == "constant"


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

    def fixed_variables(self) -> list[Variable]:
        """Parameters, calculated parameters and constants: read once, after initialisation."""
        return [v for v in self.variables.values() if v.fixed]


@dataclass(frozen=True)
class Field:
    """One field of a channel's JSON message: a scalar, or an array of scalars."""

    name: str
    variables: tuple[str, ...]   # one name for a scalar, the elements for an array
    is_array: bool
    type: str
    unit: str
    description: str
    constant: bool = False       # every variable is fixed during the run: read once, recorded once


@dataclass(frozen=True)
class Channel:
    """One expanded MCAP topic (``grid``: an array field also published as a ``foxglove.Grid``)."""

    topic: str
    instance: str
    fields: tuple[Field, ...]
    every: int
    grid: GridSpec | None = None

    def field(self, name: str) -> Field:
        return next(f for f in self.fields if f.name == name)


@dataclass(frozen=True)
class System:
    """A scenario whose every name has been found in the FMUs."""

    scenario: Scenario
    fmus: dict[str, FmuInfo]
    connections: tuple[Connection, ...]
    channels: tuple[Channel, ...]
    rings: tuple[int, ...]
    film: str = "h_min"          # the ring output the per-cycle summary reports as the film: h_gap if there
    evaporated: bool = False     # the ring pack has V_evaporated (the per-cycle summary books it where it is)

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
            variability=str(v.variability), unit=unit, description=v.description or "", start=v.start,
            min=_bound(v, "min"), max=_bound(v, "max"))
    return FmuInfo(instance=instance, path=Path(path), guid=description.guid,
                   model_name=description.modelName, generation_tool=description.generationTool or "",
                   generation_date=description.generationDateAndTime or "",
                   model_identifier=(description.coSimulation.modelIdentifier
                                     if description.coSimulation is not None else description.modelName),
                   variables=variables)


def _bound(v, which: str) -> float | None:
    """The ``min``/``max`` of a variable (its own, else its declared type's) as a float, or None."""
    text = getattr(v, which, None)
    if text is None and getattr(v, "declaredType", None) is not None:
        text = getattr(v.declaredType, which, None)
    try:
        return None if text is None else float(text)
    except (TypeError, ValueError):
        return None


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


def _param_error(scenario: Scenario, spec, name: str, message: str) -> ScenarioError:
    """An error about parameter ``name`` of ``spec``, naming where it was given (file and key, or --set)."""
    if name in spec.set_by_command:
        return ScenarioError(f"{spec.parameter_key(name)}: {message}")
    return ScenarioError(f"{scenario.file}: key '{spec.parameter_key(name)}': {message}")


def _check_parameters(scenario: Scenario, fmus: dict[str, FmuInfo]) -> None:
    """Every parameter exists, is settable, has the FMU's type and lies in the FMU's [min, max]."""
    connected = {c.target for c in scenario.connections}
    for spec in scenario.fmus:
        for name, value in spec.parameters:
            key = spec.parameter_key(name)
            if name in spec.set_by_command and name not in fmus[spec.name].variables:
                info = fmus[spec.name]
                names = [v.name for v in info.variables.values() if v.causality in ("parameter", "input")]
                raise _param_error(scenario, spec, name, f"{info.path.name} has no variable {name!r} (closest "
                                   f"parameters/inputs: {_close_names(name, names)})")
            var = _lookup(scenario, fmus, key, VarRef(spec.name, name), ("parameter", "input"))
            if VarRef(spec.name, name) in connected:
                raise _param_error(scenario, spec, name, f"{spec.name}.{name} is a connected input; its value "
                                   "comes from the connection")
            ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
                  "Integer": isinstance(value, int) and not isinstance(value, bool),
                  "Boolean": isinstance(value, bool),
                  "String": isinstance(value, str)}.get(var.type, False)
            if not ok:
                raise _param_error(scenario, spec, name, f"{spec.name}.{name} is {var.type}, got {value!r}")
            if var.type in ("Real", "Integer"):
                if not math.isfinite(value):
                    raise _param_error(scenario, spec, name, f"{spec.name}.{name} must be finite, got {value!r}")
                if (var.min is not None and value < var.min) or (var.max is not None and value > var.max):
                    lo = "-inf" if var.min is None else f"{var.min:g}"
                    hi = "inf" if var.max is None else f"{var.max:g}"
                    unit = "" if var.unit in ("", "-", "1") else f" {var.unit}"
                    raise _param_error(scenario, spec, name, f"{spec.name}.{name} = {value!r} is outside "
                                       f"[{lo}, {hi}]{unit} (the range in {fmus[spec.name].path.name}'s "
                                       "modelDescription)")
            if var.type == "String" and _names_a_file(name, value, spec):
                problem = file_problem(Path(value))
                if problem:
                    raise _param_error(scenario, spec, name, f"{value}: {problem}")


def _names_a_file(name: str, value: str, spec) -> bool:
    """A string parameter that names a file: ``model_file``, ``*_file``, or given as ``{ path = ... }``."""
    return bool(value.strip()) and (name.endswith("_file") or name in spec.path_parameters)


def file_problem(path: Path) -> str:
    """What keeps ``path`` from being a model file the FMU can read ("" if nothing).

    The twin checks the file itself (there, a regular file of at most
    ``MAX_MODEL_BYTES``, checked on the open descriptor before it is read, not
    empty, UTF-8 TOML); the FMU checks its content (keys, ranges) when it is
    initialised.
    """
    import tomllib

    from ringpack.filelimits import MAX_MODEL_BYTES

    from .files import read_bytes

    if path.is_dir():
        return "is a directory, not a model file"
    try:
        data = read_bytes(path, MAX_MODEL_BYTES)
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    except ValueError as exc:        # a device, a FIFO, or too large: nothing read
        return f"{exc}; a model file is a regular file of at most {MAX_MODEL_BYTES} bytes"
    if not data.strip():
        return "the file is empty"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        return f"not a text (UTF-8) file: byte 0x{data[exc.start]:02x} at offset {exc.start}"
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        return f"not valid TOML: {exc}"
    except RecursionError:
        return "not valid TOML: arrays or tables nested too deeply"
    return ""


def fmu_archive_problem(path: Path) -> str:
    """What keeps the FMU file ``path`` from being read safely ("" if nothing; see :data:`twin.files.FMU_LIMITS`).

    Checked before fmpy reads or extracts anything: a regular file, a zip
    archive, entry names inside it (no ``..``, no absolute path, no link), the
    declared sizes and compression ratios, and a ``modelDescription.xml`` within
    the text limit.
    """
    from .files import FMU_LIMITS, open_archive, open_regular

    try:
        if path.suffix.lower() == ".xml":       # a modelDescription.xml given on its own
            with open_regular(path, FMU_LIMITS.text_bytes):
                return ""
        with open_archive(path, FMU_LIMITS) as zf:
            try:
                info = zf.getinfo("modelDescription.xml")
            except KeyError:
                return "not an FMU: no modelDescription.xml in the archive"
            if info.file_size > FMU_LIMITS.text_bytes:
                return (f"its modelDescription.xml declares {info.file_size} bytes, more than the limit of "
                        f"{FMU_LIMITS.text_bytes}")
    except OSError as exc:
        return f"cannot read it ({exc.strerror or exc})"
    except ValueError as exc:
        return f"not a readable FMU archive: {exc}"
    return ""


def _ring_indices(info: FmuInfo, template: str) -> tuple[int, ...]:
    pattern = re.compile("^" + re.escape(template).replace(r"\{k\}", r"(\d+)") + "$")
    found = sorted({int(m.group(1)) for name in info.variables for m in [pattern.match(name)] if m})
    return tuple(found)


def _array_elements(info: FmuInfo, template: str) -> tuple[str, ...]:
    pattern = re.compile("^" + re.escape(template).replace(r"\[\*\]", r"\[(\d+)\]") + "$")
    found = sorted((int(m.group(1)), name) for name in info.variables for m in [pattern.match(name)] if m)
    return tuple(name for _, name in found)


def array_description(descriptions: list[str]) -> str:
    """One description for the elements of an array: the element number replaced by ``j``.

    ``["Height of sample 1 [m]", "Height of sample 2 [m]", ...]`` -> ``"Height of sample j [m]"``
    (checked against the second element); else the first, as "element 1: ...".
    """
    first = descriptions[0]
    if len(descriptions) == 1:
        return first
    pattern = r"(?<![\d.])1(?!\d)"
    template = re.sub(pattern, "\x00", first)
    if "\x00" in template and template.replace("\x00", "2") == descriptions[1]:
        text, unit = re.match(r"^(.*?)((?: \[[^\]]*\])?)$", template.replace("\x00", "j")).groups()
        return f"{text} (j = 1..{len(descriptions)}){unit}"
    return f"element 1 of {len(descriptions)}: {first}"


def _field(scenario: Scenario, info: FmuInfo, key: str, name: str, variables: tuple[str, ...],
           is_array: bool) -> Field:
    found = []
    for vname in variables:
        var = _lookup(scenario, {info.instance: info}, key, VarRef(info.instance, vname),
                      ("output", "input", "parameter", "calculatedParameter", "local"))
        if var.type not in ("Real", "Integer", "Boolean"):
            raise ScenarioError(f"{scenario.file}: key '{key}': {info.instance}.{vname} is {var.type}; "
                                "only numbers and booleans can be recorded")
        if found and (var.type, var.unit) != (found[0].type, found[0].unit):
            raise ScenarioError(f"{scenario.file}: key '{key}': {info.instance}.{vname} is {var.type} "
                                f"[{var.unit}] but {found[0].name} is {found[0].type} [{found[0].unit}]; "
                                "an array needs one type and unit")
        found.append(var)
    description = array_description([v.description for v in found]) if is_array else found[0].description
    return Field(name=name, variables=variables, is_array=is_array, type=found[0].type, unit=found[0].unit,
                 description=description, constant=all(v.fixed for v in found))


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
        for template in spec.variables + spec.optional:
            vname = sub(template)
            if template in spec.optional and vname not in info.variables:
                continue   # an output this FMU does not have (yet)
            fname = re.sub(r"^.*\[\{k\}\]\.", "", template) if k is not None else template
            where = "variables" if template in spec.variables else "optional"
            fields.append(_field(scenario, info, f"{spec.key}.{where}", fname, (vname,), False))
        for fname, template in spec.arrays:
            elements = _array_elements(info, sub(template))
            if not elements:
                raise ScenarioError(f"{scenario.file}: key '{spec.key}.arrays.{fname}': "
                                    f"{info.path.name} has no variables matching {sub(template)!r}")
            fields.append(_field(scenario, info, f"{spec.key}.arrays.{fname}", fname, elements, True))
        if spec.grid is not None:
            _check_grid(scenario, spec, {f.name: f for f in fields})
        channels.append(Channel(topic=sub(spec.topic), instance=spec.instance, fields=tuple(fields),
                                every=spec.every, grid=spec.grid))
    return channels


def _check_grid(scenario: Scenario, spec: ChannelSpec, fields: dict[str, Field]) -> None:
    grid = spec.grid
    shown, at = fields[grid.field], fields[grid.positions]
    if len(shown.variables) != len(at.variables):
        raise ScenarioError(f"{scenario.file}: key '{grid.key}.positions': {grid.positions} has "
                            f"{len(at.variables)} elements, {grid.field} {len(shown.variables)}")
    if at.unit not in ("m", ""):
        raise ScenarioError(f"{scenario.file}: key '{grid.key}.positions': the cells' positions must be "
                            f"lengths [m], {grid.positions} is [{at.unit}]")


def _check_summary(scenario: Scenario, fmus: dict[str, FmuInfo], rings: tuple[int, ...], film: str,
                   evaporated: bool = False) -> None:
    from .cycles import summary_variables

    for key, ref in summary_variables(scenario.summary, scenario.run, rings, film, evaporated):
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
        problem = fmu_archive_problem(spec.path) if given is None else ""
        if problem:
            raise ScenarioError(f"{scenario.file}: key '{spec.key}.file': {spec.path}: {problem}")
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
    film = "h_gap" if rings and all(f"ring[{k}].h_gap" in rp.variables for k in rings) else "h_min"
    evaporated = "V_evaporated" in rp.variables
    _check_summary(scenario, fmus, rings, film, evaporated)
    return System(scenario=scenario, fmus=fmus, connections=scenario.connections,
                  channels=tuple(channels), rings=rings, film=film, evaporated=evaporated)

