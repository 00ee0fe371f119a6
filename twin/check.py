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
  slave module names are unique across the FMUs; the Linux binary carries the
  exit-crash fix (:mod:`fmi_support.binary`).

Usage: ``python -m twin check [--fmus build/fmus]``; exit status 1 on any error.
"""
from __future__ import annotations

import argparse
import logging
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

__all__ = ["Finding", "run_checks", "check_fmu", "check_model_description", "add_arguments", "run"]

DEFAULT_DIR = Path(__file__).resolve().parents[1] / "build" / "fmus"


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


def check_model_description(xml: bytes, name: str = "FMU") -> list[Finding]:
    """This project's rules for one modelDescription.xml (see the module docstring)."""
    from fmi_support.interface import Variable
    from fmi_support.xmldesc import interface_guid

    root = ElementTree.fromstring(xml)
    out: list[Finding] = []

    def bad(message, severity="error"):
        out.append(Finding(name, "project", severity, message))

    units = {u.get("name") for u in root.iterfind("UnitDefinitions/Unit")}
    cosim = root.find("CoSimulation")
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate"):
        if cosim is None or cosim.get(flag) != "true":
            bad(f"CoSimulation/@{flag} is not true")
    variables, listing = list(root.iterfind("ModelVariables/ScalarVariable")), []
    for sv in variables:
        vname, causality = sv.get("name"), sv.get("causality", "local")
        typed = next(iter(sv))
        unit = typed.get("unit") if typed.tag == "Real" else "-"
        if typed.tag == "Real" and not unit:
            bad(f"Real variable {vname} has no unit")
        elif typed.tag == "Real" and unit not in units:
            bad(f"unit {unit!r} of {vname} is not defined in UnitDefinitions")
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
        listing.append(Variable(vname, causality, typed.tag, unit, text, variability=sv.get("variability")))
    outputs = [str(i + 1) for i, sv in enumerate(variables) if sv.get("causality") == "output"]
    for section in ("Outputs", "InitialUnknowns"):
        listed = [u.get("index") for u in root.iterfind(f"ModelStructure/{section}/Unknown")]
        if listed != outputs:
            bad(f"ModelStructure/{section} lists {len(listed)} unknowns, expected the {len(outputs)} "
                f"outputs in order")
    expected = interface_guid(root.get("modelName"), tuple(listing))
    if root.get("guid") != expected:
        bad(f"GUID {root.get('guid')} is not the interface GUID {expected}")
    return out


def _binary(path: Path, zf: zipfile.ZipFile) -> list[Finding]:
    from fmi_support.binary import PatchError, patch_export_library

    found = []
    for entry in zf.namelist():
        if entry.startswith("binaries/linux64/") and entry.endswith(".so"):
            data = zf.read(entry)
            try:
                if patch_export_library(data) != data:
                    found.append(Finding(path.name, "project", "error", f"{entry} lacks the exit-crash fix "
                                         f"(rebuild with twin build)"))
            except PatchError as exc:
                found.append(Finding(path.name, "project", "error", f"{entry}: {exc}"))
    return found


def check_fmu(path: Path) -> list[Finding]:
    """All checks of one FMU file."""
    path = Path(path)
    findings = _fmpy(path) + _fmutool(path)
    with zipfile.ZipFile(path) as zf:
        findings += check_model_description(zf.read("modelDescription.xml"), path.name)
        findings += _binary(path, zf)
    return findings


def run_checks(fmu_dir=DEFAULT_DIR) -> list[Finding]:
    """Check every ``*.fmu`` in ``fmu_dir``; also that their slave module names differ."""
    paths = sorted(Path(fmu_dir).glob("*.fmu"))
    if not paths:
        return [Finding(str(fmu_dir), "project", "error", "no .fmu files found (run twin build first)")]
    findings: list[Finding] = []
    modules: dict[str, str] = {}
    for path in paths:
        findings += check_fmu(path)
        with zipfile.ZipFile(path) as zf:
            module = zf.read("resources/slavemodule.txt").decode().strip()
        if module in modules:
            findings.append(Finding(path.name, "project", "error", f"slave module {module!r} is also used by "
                                    f"{modules[module]}; one process would run only one of them"))
        modules[module] = path.name
    return findings


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``twin check``."""
    parser.add_argument("--fmus", type=Path, default=DEFAULT_DIR,
                        help="directory with the built FMUs (default build/fmus)")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the checks, print the findings; 1 if any error, else 0."""
    findings = run_checks(args.fmus)
    for f in findings:
        print(f)
    errors = sum(f.severity == "error" for f in findings)
    n = len(list(Path(args.fmus).glob("*.fmu")))
    print(f"twin check: {n} FMU(s), {errors} error(s), {len(findings) - errors} warning(s)")
    return 1 if errors else 0


def main(argv=None) -> int:
    """Entry point of ``python -m twin.check``."""
    parser = add_arguments(argparse.ArgumentParser(prog="twin check", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
