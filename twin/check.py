"""``twin check``: compliance checks of the built FMUs.

Three independent checkers per FMU:

* ``fmpy``: :func:`fmpy.validate_fmu` (XML schema, names, ModelStructure, start
  values, causality/variability, units);
* ``fmutool``: the checkers of fmu-manipulation-toolbox (FMI 2.0 XSD and the
  semantic rules the schema cannot express);
* ``project``: this project's own rules, for each of the three FMUs -- every
  Real has a unit that is defined in ``<UnitDefinitions>``; every description
  ends with ``[unit]`` (the Real's own unit); ``<Outputs>`` and
  ``<InitialUnknowns>`` list exactly the outputs; start values lie inside
  ``min``/``max``; inputs and parameters have a range (warning if not); the
  GUID is the one derived from the interface; the FMU-state flags are set; the
  slave module names are unique across the FMUs; the Linux binary is the
  project's launcher and pythonfmu's binary beside it carries the exit-crash
  fix (:mod:`fmi_support.binary`); plus the rules for strict importers listed
  in :func:`check_model_description`.

Each FMU's Linux baseline is reported too: the newest glibc and libstdc++
symbol versions its binaries (launcher, pythonfmu's binary and, standalone, the
bundled runtime) need from the machine (:mod:`twin.abi`).

Usage: ``python -m twin check [--fmus build/fmus | --fmus path/to/X.fmu]``; exit
status 1 on any error.
"""
from __future__ import annotations

import argparse
import json
import logging
import re
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

from .abi import abi_baseline, describe_baseline
from .files import FMU_LIMITS, open_archive, read_entry

__all__ = ["Finding", "run_checks", "check_fmu", "check_model_description", "add_arguments", "run"]

DEFAULT_DIR = Path(__file__).resolve().parents[1] / "build" / "fmus"
#: Largest binary read into memory to be checked (the launcher, pythonfmu's library). [bytes]
_BINARY_BYTES = 64 << 20


@dataclass(frozen=True)
class Finding:
    """One problem found in one FMU.

    Parameters
    ----------
    fmu : str
        FMU file name.
    checker : str
        ``fmpy``, ``fmutool`` or ``project``.
    severity : str
        ``error`` or ``warning``.
    message : str
        What is wrong, naming the variable where there is one.
    """

    fmu: str
    checker: str
    severity: str
    message: str

    def __str__(self) -> str:
        return f"{self.fmu}: [{self.checker}] {self.severity}: {self.message}"


def _fmpy(path: Path) -> list[Finding]:
    from fmpy.validation import validate_fmu

    return [Finding(path.name, "fmpy", "error", p) for p in validate_fmu(str(path))]


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def _fmutool(path: Path) -> list[Finding]:
    from fmu_manipulation_toolbox.checker import get_checkers
    from fmu_manipulation_toolbox.operations import FMU

    logger = logging.getLogger("fmu_manipulation_toolbox")
    handler = _Collect()
    logger.addHandler(handler)
    try:
        with FMU(str(path)) as fmu:
            for checker in get_checkers():
                fmu.apply_operation(checker())
    except Exception as exc:  # noqa: BLE001 -- a checker crash is a finding, not a traceback
        handler.messages.append(f"checker failed: {type(exc).__name__}: {exc}")
    finally:
        logger.removeHandler(handler)
    return [Finding(path.name, "fmutool", "error", m) for m in handler.messages]


#: Display units that are not unit expressions but that tools know.
_DISPLAY_ONLY = ("%",)
_UTC = re.compile(r"\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}Z")


def _declared_types(model: str) -> dict[str, str]:
    """FMI type of each output of ``model`` as the project lists it (non-Real ones only)."""
    from enginemodel.interface import ENGINE_OUTPUT_TYPES, LUBRICATOR_OUTPUT_TYPES
    from ringpack.outputs import FMI_TYPES, RING_OUTPUTS

    if model == "Engine":
        return dict(ENGINE_OUTPUT_TYPES)
    if model == "Lubricator":
        return dict(LUBRICATOR_OUTPUT_TYPES)
    if model == "RingPack":
        ring = {n for n, _, _ in RING_OUTPUTS}
        return {(f"ring[*].{n}" if n in ring else n): t for n, t in FMI_TYPES.items()}
    return {}


def check_model_description(xml: bytes, name: str = "FMU", manifest: dict | None = None) -> list[Finding]:
    """This project's rules for one modelDescription.xml (see the module docstring).

    Parameters
    ----------
    xml : bytes
        Content of ``modelDescription.xml``.
    name : str
        FMU name for the findings.
    manifest : dict or None
        The FMU's ``resources/fmu_build.json``; the GUID is checked against the
        interface and this build identity (bundled model and solver version).
    """
    from fmi_support.interface import Variable, is_float_noise
    from fmi_support.units import DEFAULT_DISPLAY_UNITS, is_unit_string
    from fmi_support.xmldesc import build_identity, interface_guid

    root = ElementTree.fromstring(xml)
    out: list[Finding] = []

    def bad(message, severity="error"):
        out.append(Finding(name, "project", severity, message))

    units = {u.get("name"): {d.get("name") for d in u.iterfind("DisplayUnit")}
             for u in root.iterfind("UnitDefinitions/Unit")}
    for unit, displays in units.items():
        if not is_unit_string(unit):
            bad(f"unit {unit!r} is not a unit expression (use e.g. '1', 'g/(kW.h)')")
        for d in sorted(displays):
            if not (is_unit_string(d) or d in _DISPLAY_ONLY):
                bad(f"display unit {d!r} of {unit!r} is not a unit expression")
    cosim = root.find("CoSimulation")
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate"):
        if cosim is None or cosim.get(flag) != "true":
            bad(f"CoSimulation/@{flag} is not true")
    stamp = root.get("generationDateAndTime", "")
    if not _UTC.fullmatch(stamp):
        bad(f"generationDateAndTime {stamp!r} is not UTC in the form YYYY-MM-DDThh:mm:ssZ")
    experiment = root.find("DefaultExperiment")
    if experiment is None:
        bad("no DefaultExperiment (tools get no stop time or step hint)")
    else:
        t0, t1, h = (float(experiment.get(k, "nan")) for k in ("startTime", "stopTime", "stepSize"))
        if not (t0 < t1 and 0.0 < h <= t1 - t0):
            bad(f"DefaultExperiment start {t0}, stop {t1}, step {h} is not a run (start < stop, "
                f"0 < step <= stop - start)")
    declared = _declared_types(root.get("modelName", ""))
    variables, listing = list(root.iterfind("ModelVariables/ScalarVariable")), []
    for sv in variables:
        vname, causality = sv.get("name"), sv.get("causality", "local")
        typed = next(iter(sv))
        unit = typed.get("unit") if typed.tag == "Real" else "-"
        if typed.tag == "Real" and not unit:
            bad(f"Real variable {vname} has no unit")
        elif typed.tag == "Real" and unit not in units:
            bad(f"unit {unit!r} of {vname} is not defined in UnitDefinitions")
        display = typed.get("displayUnit")
        if display is not None and display not in units.get(unit, ()):
            bad(f"display unit {display!r} of {vname} is not defined for its unit {unit!r}")
        if typed.tag == "Real" and display is None and unit in DEFAULT_DISPLAY_UNITS:
            bad(f"{vname} [{unit}] names no displayUnit (e.g. {DEFAULT_DISPLAY_UNITS[unit]!r}): tools "
                f"would show SI {unit}")
        text = sv.get("description", "")
        if not (text.endswith(f"[{unit}]") if typed.tag == "Real" else text.rstrip().endswith("]")):
            bad(f"description of {vname} does not end with its unit [{unit}]: {text!r}")
        if typed.tag in ("Real", "Integer"):
            lo, hi, start = (typed.get(k) for k in ("min", "max", "start"))
            if start is not None and ((lo is not None and float(start) < float(lo))
                                      or (hi is not None and float(start) > float(hi))):
                bad(f"start value {start} of {vname} is outside [{lo}, {hi}]")
            if causality in ("input", "parameter") and (lo is None or hi is None):
                bad(f"{causality} {vname} has no {'min' if lo is None else 'max'}", "warning")
            for key in ("min", "max", "nominal"):
                value = typed.get(key)
                if value is not None and is_float_noise(float(value)):
                    bad(f"{key} of {vname} is {value}: float noise (a short decimal plus rounding error)")
        pattern = re.sub(r"\[\d+\]\.", "[*].", vname)
        want = declared.get(pattern) if causality == "output" else None
        if want is not None and typed.tag != want:
            bad(f"{vname} is {typed.tag}, but the interface declares it {want} (a count or a flag)")
        listing.append(Variable(vname, causality, typed.tag, unit, text, variability=sv.get("variability")))
    outputs = [str(i + 1) for i, sv in enumerate(variables) if sv.get("causality") == "output"]
    initial = [str(i + 1) for i, sv in enumerate(variables)
               if sv.get("causality") in ("output", "calculatedParameter")]
    for section, expected in (("Outputs", outputs), ("InitialUnknowns", initial)):
        unknowns = list(root.iterfind(f"ModelStructure/{section}/Unknown"))
        listed = [u.get("index") for u in unknowns]
        if listed != expected:
            bad(f"ModelStructure/{section} lists {len(listed)} unknowns, expected the {len(expected)} "
                f"{'outputs' if section == 'Outputs' else 'outputs and calculated parameters'} in order")
        if section == "Outputs":
            undeclared = [u.get("index") for u in unknowns if u.get("dependencies") is None]
            if undeclared:
                bad(f"ModelStructure/Outputs: {len(undeclared)} outputs declare no dependencies "
                    f"(importers then assume direct feedthrough from every input), first index "
                    f"{undeclared[0]}")
    expected_guid = interface_guid(root.get("modelName"), tuple(listing), build_identity(manifest))
    if root.get("guid") != expected_guid:
        bad(f"GUID {root.get('guid')} is not the interface and build GUID {expected_guid}")
    if manifest is not None and not (manifest.get("model_sha256") and manifest.get("solver_version")):
        bad("the build manifest names no model_sha256 or solver_version (the GUID must include both)")
    return out


def _entries_sha256(zf: zipfile.ZipFile, root: str, names: list[str]) -> str:
    """:func:`twin.build.tree_sha256` of the entries ``names`` below ``root``, streamed from the archive."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(names):
        h.update(name[len(root):].encode() + b"\0")
        with zf.open(name) as fh:
            while piece := fh.read(1 << 20):
                h.update(piece)
        h.update(b"\0")
    return h.hexdigest()


def _archive(path: Path, zf: zipfile.ZipFile, manifest: dict, model_identifier: str) -> list[Finding]:
    """Rules on the FMU's files: platforms shipped, the bundled model's hash."""
    found = []
    names = zf.namelist()
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    if platforms != ["linux64"]:
        found.append(Finding(path.name, "project", "error", f"binaries for {platforms}: ship only "
                             "platforms that run (linux64)"))
    if f"binaries/linux64/{model_identifier}.so" not in names:
        found.append(Finding(path.name, "project", "error", f"binaries/linux64/{model_identifier}.so missing"))
    model = [n for n in names if n.startswith("resources/model/") and not n.endswith("/")]
    digest = _entries_sha256(zf, "resources/model/", model)
    if manifest.get("model_sha256") != digest:
        found.append(Finding(path.name, "project", "error", f"the bundled model's sha256 is {digest}, the "
                             f"manifest says {manifest.get('model_sha256')}"))
    return found


def _binary(path: Path, zf: zipfile.ZipFile, model_identifier: str) -> list[Finding]:
    """The launcher is ours and pythonfmu's binary beside it carries the exit-crash fix."""
    from fmi_support.binary import PatchError, patch_export_library

    found = []
    names = zf.namelist()
    launcher, pythonfmu = (f"binaries/linux64/{model_identifier}{s}" for s in (".so", ".pythonfmu.so"))
    if launcher in names and b"RINGPACK_FMU_PYTHON_ENV" not in read_entry(zf, launcher, _BINARY_BYTES):
        found.append(Finding(path.name, "project", "error", f"{launcher} is not the project's launcher "
                             f"(fmi_support/launcher.c); rebuild with twin build"))
    if pythonfmu not in names:
        found.append(Finding(path.name, "project", "error", f"{pythonfmu} missing (rebuild with twin build)"))
        return found
    data = read_entry(zf, pythonfmu, _BINARY_BYTES)
    try:
        if patch_export_library(data) != data:
            found.append(Finding(path.name, "project", "error", f"{pythonfmu} lacks the exit-crash fix "
                                 f"(rebuild with twin build)"))
    except PatchError as exc:
        found.append(Finding(path.name, "project", "error", f"{pythonfmu}: {exc}"))
    return found


def check_fmu(path: Path) -> list[Finding]:
    """All checks of one FMU file; an archive over the limits of :data:`twin.files.FMU_LIMITS` (or with
    ``..`` entries) is one finding, and no checker reads it."""
    from .system import fmu_archive_problem

    path = Path(path)
    problem = fmu_archive_problem(path)
    if problem:
        return [Finding(path.name, "project", "error", problem)]
    findings = _fmpy(path) + _fmutool(path)
    with open_archive(path, FMU_LIMITS) as zf:
        xml = read_entry(zf, "modelDescription.xml", FMU_LIMITS.text_bytes)
        try:
            manifest = json.loads(read_entry(zf, "resources/fmu_build.json", FMU_LIMITS.text_bytes))
        except KeyError:
            manifest = {}
            findings.append(Finding(path.name, "project", "error", "resources/fmu_build.json missing"))
        findings += check_model_description(xml, path.name, manifest)
        identifier = ElementTree.fromstring(xml).find("CoSimulation").get("modelIdentifier", path.stem)
        findings += _archive(path, zf, manifest, identifier)
        findings += _binary(path, zf, identifier)
    return findings


def run_checks(fmu_dir=DEFAULT_DIR) -> list[Finding]:
    """Check every ``*.fmu`` in ``fmu_dir`` (or the one FMU it names); also that their slave module names differ."""
    from .system import fmu_archive_problem

    paths = _fmu_paths(fmu_dir)
    if not paths:
        return [Finding(str(fmu_dir), "project", "error", "no .fmu files found (run twin build first)")]
    findings: list[Finding] = []
    modules: dict[str, str] = {}
    for path in paths:
        findings += check_fmu(path)
        if fmu_archive_problem(path):
            continue                      # refused: its one finding is above
        with open_archive(path, FMU_LIMITS) as zf:
            module = read_entry(zf, "resources/slavemodule.txt", FMU_LIMITS.text_bytes).decode().strip()
        if module in modules:
            findings.append(Finding(path.name, "project", "error", f"slave module {module!r} is also used by "
                                    f"{modules[module]}; one process would run only one of them"))
        modules[module] = path.name
    return findings


def _fmu_paths(fmu_dir) -> list[Path]:
    """The FMU ``fmu_dir`` names, or every ``*.fmu`` in it."""
    fmu_dir = Path(fmu_dir)
    return [fmu_dir] if fmu_dir.suffix == ".fmu" and fmu_dir.is_file() else sorted(fmu_dir.glob("*.fmu"))


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``twin check``."""
    parser.add_argument("--fmus", type=Path, default=DEFAULT_DIR,
                        help="directory with the built FMUs, or one .fmu file (default build/fmus)")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the checks, print the findings; 1 if any error, else 0."""
    findings = run_checks(args.fmus)
    for f in findings:
        print(f)
    from .system import fmu_archive_problem

    paths = _fmu_paths(args.fmus)
    for path in paths:
        if fmu_archive_problem(path):
            continue          # refused above; nothing of it is read
        with open_archive(path, FMU_LIMITS) as zf:   # the entries within the archive limits
            print(f"{path.name} needs on Linux: {describe_baseline(abi_baseline(zf))}")
    errors = sum(f.severity == "error" for f in findings)
    n = len(paths)
    print(f"twin check: {n} FMU(s), {errors} error(s), {len(findings) - errors} warning(s)")
    return 1 if errors else 0


def main(argv=None) -> int:
    """Entry point of ``python -m twin.check``."""
    parser = add_arguments(argparse.ArgumentParser(prog="twin check", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
