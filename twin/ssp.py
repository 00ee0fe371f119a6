"""``twin export SCENARIO --ssp OUT.ssp``: the twin as an SSP 1.0 system other tools can load.

The archive holds ``SystemStructure.ssd`` (the three FMUs as components, their
inputs and outputs as connectors, the scenario's parameter values and the
initial load as inline parameter sets, the connections, and a
``DefaultExperiment`` with the Open Simulation Platform's fixed-step
annotation) and the FMUs under ``resources/``. SSP has no signal source, so
the load profile travels as data (``resources/twin_load_profile.json``) and the
importer drives the ``load`` inputs itself; :func:`run_libcosim` does that for
libcosim with an override manipulator, evaluating the same profile at the
start of every step from the Engine's crank angle, as the fmpy master does.

An archive read back (:func:`read_ssp`; :func:`run_libcosim` does so before
libcosim unpacks it) is untrusted input: its entry names must be relative
paths inside the archive (no ``..``, no absolute or drive paths, no symbolic
links, no duplicates), their number and declared sizes are bounded
(:data:`SSP_LIMITS`), the SSD is read with a size limit and without a DTD, and
every component's ``source`` must name an entry of the archive.

libcosim couples Jacobi-style (all FMUs step from inputs set after the
previous step). With ``run.algorithm = "jacobi"`` the fmpy master makes the
same calls with the same values in the same order, so the two agree to
round-off (the tests ask 1e-12 relative); with Gauss-Seidel they differ by
the coupling lag of one communication step.
"""
from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree
from xml.sax.saxutils import quoteattr

from .errors import ScenarioError
from .files import ArchiveLimits, atomic_output, bad_entry_name, open_archive, read_entry
from .scenario import LOAD_SOURCE
from .system import System

__all__ = ["ssd_xml", "write_ssp", "read_ssp", "SspArchive", "SSP_LIMITS", "run_libcosim", "add_arguments", "run"]

_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
       'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


#: SI base-unit exponents (and factor) of the units the FMUs use, for ``ssd:Units``.
_UNITS = {
    "1": {}, "-": {}, "%": {"factor": 0.01}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "s": {"s": 1},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m2/s": {"m": 2, "s": -1},
    "m3": {"m": 3}, "m3/s": {"m": 3, "s": -1}, "K": {"K": 1}, "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2}, "Pa.s": {"kg": 1, "m": -1, "s": -1},
    "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}, "kg/m3": {"kg": 1, "m": -3},
    "g/kWh": {"m": -2, "s": 2, "factor": 1e-3 / 3.6e6},
}


def _units_xml(units: set[str]) -> list[str]:
    lines = ["  <ssd:Units>"]
    for unit in sorted(units):
        attrs = " ".join(f'{k}="{v!r}"' if k == "factor" else f'{k}="{v}"' for k, v in _UNITS[unit].items())
        lines.append(f"    <ssc:Unit name={quoteattr(unit)}><ssc:BaseUnit {attrs}/></ssc:Unit>")
    return lines + ["  </ssd:Units>"]


def _value(typ: str, value) -> str:
    if typ == "Real":
        return f'<ssv:Real value="{float(value)!r}"/>'
    if typ == "Integer":
        return f'<ssv:Integer value="{int(value)}"/>'
    if typ == "Boolean":
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    return f"<ssv:String value={quoteattr(str(value))}/>"


def ssd_xml(system: System, step_ns: int, stop_s: float | None = None) -> str:
    """The ``SystemStructure.ssd`` text of ``system``.

    Parameters
    ----------
    system : System
        The resolved scenario.
    step_ns : int
        Communication step for the OSP fixed-step annotation. [ns]
    stop_s : float, optional
        ``DefaultExperiment`` stop time. [s]
    """
    s = system.scenario
    load0 = s.load.value(0.0)
    used: set[str] = set()
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription {_NS} version="1.0" name={quoteattr(s.name)}>',
             f'  <ssd:System name="twin" description={quoteattr(s.description or s.name)}>',
             "    <ssd:Elements>"]
    for spec in s.fmus:
        info = system.fmus[spec.name]
        lines.append(f'      <ssd:Component name="{spec.name}" type="application/x-fmu-sharedlibrary" '
                     f'source="resources/{spec.name}.fmu">')
        lines.append("        <ssd:Connectors>")
        for v in info.variables.values():
            if v.causality in ("input", "output") and v.type in ("Real", "Integer", "Boolean", "String"):
                unit = ""
                if v.type == "Real" and v.unit in _UNITS:   # units SSP can define; others stay unnamed
                    unit = f" unit={quoteattr(v.unit)}"
                    used.add(v.unit)
                lines.append(f'          <ssd:Connector name={quoteattr(v.name)} kind="{v.causality}">'
                             f"<ssc:{v.type}{unit}/></ssd:Connector>")
        lines.append("        </ssd:Connectors>")
        params = [(name, value) for name, value in spec.parameters]
        params += [(c.target.variable, load0) for c in s.connections
                   if c.source is None and c.target.instance == spec.name]
        if params:
            lines += ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>",
                      "            <ssd:ParameterValues>",
                      f'              <ssv:ParameterSet version="1.0" name="{spec.name}">',
                      "                <ssv:Parameters>"]
            for name, value in params:
                lines.append(f"                  <ssv:Parameter name={quoteattr(name)}>"
                             f"{_value(info.variables[name].type, value)}</ssv:Parameter>")
            lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>",
                      "            </ssd:ParameterValues>", "          </ssd:ParameterBinding>",
                      "        </ssd:ParameterBindings>"]
        lines.append("      </ssd:Component>")
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for c in s.connections:
        if c.source is None:
            continue
        lines.append(f'      <ssd:Connection startElement="{c.source.instance}" '
                     f'startConnector={quoteattr(c.source.variable)} endElement="{c.target.instance}" '
                     f'endConnector={quoteattr(c.target.variable)}/>')
    lines += ["    </ssd:Connections>", "  </ssd:System>"]
    if used:
        lines += _units_xml(used)
    stop = f' stopTime="{stop_s!r}"' if stop_s is not None else ""
    lines += [f'  <ssd:DefaultExperiment startTime="{s.run.start_ns / 1e9!r}"{stop}>',
              "    <ssd:Annotations>",
              '      <ssc:Annotation type="com.opensimulationplatform">',
              f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step_ns / 1e9!r}"/></osp:Algorithm>',
              "      </ssc:Annotation>", "    </ssd:Annotations>", "  </ssd:DefaultExperiment>",
              "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def _profile_json(system: System) -> str:
    s = system.scenario
    return json.dumps({
        "description": "Engine load set point of the twin scenario; drive these inputs with it, evaluated at "
                       "the start of each communication step and held over the step.",
        "inputs": [str(c.target) for c in s.connections if c.source is None],
        "basis": s.load.basis, "basis_unit": "revolutions since the start" if s.load.basis == "cycles" else "s",
        "crank_angle": str(s.run.crank_angle), "initial": s.load.initial,
        "changes": [{"at": c.at, "to": c.to, "ramp": c.ramp} for c in s.load.changes]}, indent=2)


def write_ssp(system: System, out: str | Path, step_ns: int, stop_s: float | None = None) -> Path:
    """Write the SSP archive ``out`` (a zip: SystemStructure.ssd + resources/*.fmu)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as part, zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd_xml(system, step_ns, stop_s))
        for spec in system.scenario.fmus:
            zf.write(system.fmus[spec.name].path, f"resources/{spec.name}.fmu")
        zf.writestr("resources/twin_load_profile.json", _profile_json(system))
    return out


#: Limits of an archive read back (:class:`twin.files.ArchiveLimits`): entries, declared uncompressed
#: bytes of one entry and in all, SSD and JSON text [bytes], the largest compression ratio of one entry.
SSP_LIMITS = ArchiveLimits(file_bytes=8 << 30, entries=1000, entry_bytes=8 << 30, total_bytes=8 << 30,
                           ratio=1000, text_bytes=16 << 20)
_SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"


@dataclass(frozen=True)
class SspArchive:
    """What :func:`read_ssp` found in an archive (nothing is extracted).

    Parameters
    ----------
    path : Path
        The archive.
    entries : tuple of str
        Its entry names.
    ssd : str
        The text of ``SystemStructure.ssd``.
    components : dict
        ``{component name: source entry}`` (``resources/RingPack.fmu``).
    load_profile : dict or None
        ``resources/twin_load_profile.json`` when present.
    """

    path: Path
    entries: tuple[str, ...]
    ssd: str
    components: dict
    load_profile: dict | None


def _text(zf: zipfile.ZipFile, name: str) -> str:
    return read_entry(zf, name, SSP_LIMITS.text_bytes).decode("utf-8")


def read_ssp(path: str | Path) -> SspArchive:
    """Read back an SSP archive (this twin's or anyone's), checking it as untrusted input.

    Raises
    ------
    ScenarioError
        Not a zip archive, an entry name that is absolute, climbs out with
        ``..``, is a link or appears twice, too many or too large entries, no
        readable ``SystemStructure.ssd`` (a DTD is refused), or a component
        whose ``source`` is not an entry of the archive.
    """
    where = Path(path)
    try:
        with open_archive(where, SSP_LIMITS) as zf:
            names = tuple(i.filename for i in zf.infolist())
            if "SystemStructure.ssd" not in names:
                raise ScenarioError(f"{where}: no SystemStructure.ssd in the archive")
            ssd = _text(zf, "SystemStructure.ssd")
            profile = (json.loads(_text(zf, "resources/twin_load_profile.json"))
                       if "resources/twin_load_profile.json" in names else None)
    except ScenarioError:
        raise
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    except ValueError as exc:   # a limit, a bad entry name, not a zip (json and decoding errors are ValueErrors)
        raise ScenarioError(f"{where}: not a readable SSP archive ({str(exc)[:240]})") from None
    except Exception as exc:   # zipfile and zlib errors of a damaged archive
        raise ScenarioError(f"{where}: not a readable SSP archive ({type(exc).__name__}: {str(exc)[:200]})") from None
    if "<!DOCTYPE" in ssd or "<!ENTITY" in ssd:
        raise ScenarioError(f"{where}: SystemStructure.ssd declares a DTD or entities, which SSP does not use")
    try:
        root = ElementTree.fromstring(ssd)
    except ElementTree.ParseError as exc:
        raise ScenarioError(f"{where}: SystemStructure.ssd is not XML: {exc}") from None
    components = {}
    for comp in root.iter(f"{_SSD}Component"):
        name, source = comp.get("name", ""), comp.get("source", "")
        why = bad_entry_name(source) or (None if source in names else "is not an entry of the archive")
        if why:
            raise ScenarioError(f"{where}: component {name[:80]!r}: source {source[:200]!r} {why}")
        components[name] = source
    return SspArchive(path=where, entries=names, ssd=ssd, components=components, load_profile=profile)


def run_libcosim(system: System, ssp_path: str | Path, step_ns: int, steps: int,
                 record: dict[str, list[str]], theta0: float = 0.0) -> dict[str, list[list[float]]]:
    """Run the archive in libcosim for ``steps`` steps, driving the load like the master.

    Parameters
    ----------
    theta0 : float
        Engine crank angle at the start (origin of a cycle-based profile). [rad]
    record : dict
        ``{instance: [variable, ...]}`` Real variables to return.

    Returns
    -------
    dict
        ``{instance: [[values at t_1], [values at t_2], ...]}`` (after every step).
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    read_ssp(ssp_path)   # checked before libcosim unpacks it
    s = system.scenario
    execution = CosimExecution.from_ssp_file(str(Path(ssp_path).resolve()), step_size=step_ns)
    index = {name: execution.slave_index_from_instance_name(name) for name in system.fmus}
    observer = CosimObserver.create_last_value()
    manipulator = CosimManipulator.create_override()
    execution.add_observer(observer)
    execution.add_manipulator(manipulator)
    load_inputs = [(index[c.target.instance], system.variable(c.target).vr) for c in s.connections
                   if c.source is None]
    angle = (index[s.run.crank_angle.instance], system.variable(s.run.crank_angle).vr)
    out = {name: [] for name in record}
    for n in range(steps):
        if n == 0 or s.load.basis == "time":
            x = n * step_ns / 1e9
        else:
            x = abs(observer.last_real_values(angle[0], [angle[1]])[0] - theta0) / (2 * math.pi)
        load = s.load.value(x)
        for slave, vr in load_inputs:
            manipulator.slave_real_values(slave, [vr], [load])
        if not execution.step():
            raise ScenarioError(f"{ssp_path}: libcosim failed at step {n + 1}")
        for name, variables in record.items():
            vrs = [system.fmus[name].variables[v].vr for v in variables]
            out[name].append(observer.last_real_values(index[name], vrs))
    return out


def add_arguments(parser):
    from .cli import _scenario_args

    _scenario_args(parser, optional=False)
    parser.add_argument("--ssp", type=Path, required=True, metavar="OUT.ssp", help="the archive to write")
    return parser


def run(args) -> int:
    from .cli import load_with_overrides
    from .master import Master
    from .system import resolve

    scenario = load_with_overrides(args)
    system = resolve(scenario)
    master = Master(system)
    values, step_ns = master.initial_state()
    end_ns = master.end_ns()    # the engine alone, stepped to the end: the run's exact length
    if end_ns is not None:
        stop = end_ns / 1e9
    elif scenario.run.duration_ns is not None:
        stop = (scenario.run.start_ns + scenario.run.duration_ns) / 1e9
    else:   # cycles at the initial speed: an estimate, the importer decides when to stop
        omega0 = values[str(scenario.run.crank_speed)]
        stop = scenario.run.start_ns / 1e9 + scenario.run.cycles * 2 * math.pi / abs(omega0)
    path = write_ssp(system, args.ssp, step_ns, stop)
    print(f"wrote {path}: {len(scenario.fmus)} FMUs, {sum(c.source is not None for c in scenario.connections)} "
          f"connections, step {step_ns / 1e6:.6g} ms, stop {stop:.6g} s; the load profile "
          f"({LOAD_SOURCE} -> {', '.join(str(c.target) for c in scenario.connections if c.source is None)}) "
          "is in resources/twin_load_profile.json")
    return 0
