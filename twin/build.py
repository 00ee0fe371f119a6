"""``twin build``: package RingPack, Engine and Lubricator as FMI 2.0 co-simulation FMUs.

Each FMU is built by pythonfmu from its slave script in ``fmu_src/`` with the
packages it needs (``fmi_support``, ``ringpack``, ``enginemodel``), its model
file (bundled as the default of the ``model_file`` parameter; N rings and M
liner samples of RingPack are fixed by it) and a build manifest
``resources/fmu_build.json`` (model file, Python and package versions, the
build environment that non-Python hosts fall back to, see
:mod:`fmi_support.embed`).  The modelDescription is completed by the slave's
``to_xml`` (:mod:`fmi_support.xmldesc`).  After packing, the pythonfmu binary
is patched so that non-Python hosts exit cleanly (:mod:`fmi_support.binary`),
and each FMU is run once in a fresh process (which also fills the numba cache).

Usage: ``python -m twin build [--model models/4t50mex_pack4.toml] [--out build/fmus]``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

__all__ = ["FmuSpec", "FMUS", "build_fmus", "build_fmu", "smoke_test", "add_arguments", "run", "REPO",
           "DEFAULT_OUT", "host_environment"]

REPO = Path(__file__).resolve().parents[1]
FMU_SRC = REPO / "fmu_src"
DEFAULT_OUT = REPO / "build" / "fmus"
_PACKAGES_RECORDED = ("numpy", "scipy", "numba", "llvmlite", "pythonfmu")


@dataclass(frozen=True)
class FmuSpec:
    """How one FMU is built.

    Parameters
    ----------
    identifier : str
        Model identifier = slave class name = FMU file stem.
    script : str
        Slave module in ``fmu_src/`` (a unique module name per FMU).
    packages : tuple of str
        Packages of ``fmu_src/`` bundled into ``resources/``.
    default_model : str
        Model file bundled when none is given, relative to the repository.
    """

    identifier: str
    script: str
    packages: tuple[str, ...]
    default_model: str


FMUS = (
    FmuSpec("RingPack", "ringpack_fmu.py", ("fmi_support", "ringpack"), "models/4t50mex_pack4.toml"),
    FmuSpec("Engine", "engine_fmu.py", ("fmi_support", "ringpack", "enginemodel"),
            "models/engine_4t50mex.toml"),
    FmuSpec("Lubricator", "lubricator_fmu.py", ("fmi_support", "ringpack", "enginemodel"),
            "models/lubricator_4t50mex.toml"),
)


def _referenced_files(model_path: Path) -> list[Path]:
    """Files a model refers to (keys ending in ``_file``), relative to its directory."""
    data = tomllib.loads(model_path.read_text(encoding="utf-8"))
    found: list[Path] = []

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key.endswith("_file") and isinstance(value, str) and value:
                    found.append(Path(value))
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(data)
    for rel in found:
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"{model_path}: referenced file {rel} must lie below the model's directory "
                             f"to be bundled into the FMU")
    return found


def _stage_model(model_path: Path, stage: Path) -> str:
    """Copy the model and the files it refers to into ``stage/model/``; return its resource path."""
    target = stage / "model"
    target.mkdir(parents=True)
    shutil.copy2(model_path, target / model_path.name)
    for rel in _referenced_files(model_path):
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(model_path.parent / rel, target / rel)
    return f"model/{model_path.name}"


def _manifest(spec: FmuSpec, model_resource: str, model_path: Path) -> dict:
    versions = {}
    for name in _PACKAGES_RECORDED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"model_identifier": spec.identifier, "model_file": model_resource,
            "model_source": str(model_path), "python_version": platform.python_version(),
            "python_env": sys.prefix, "packages": versions}


def _check_model(identifier: str, path: Path) -> None:
    """Load the model file as the FMU will, so that an error names the user's file, not the build copy."""
    if path.is_dir():
        raise ValueError(f"{identifier}: model file {path} is a directory, not a model file")
    if not path.is_file():
        raise FileNotFoundError(f"{identifier}: model file {path} not found")
    try:
        if identifier == "RingPack":
            from ringpack.model_io import load_model
            load_model(path)
        elif identifier == "Engine":
            from enginemodel.parameters import load_engine_params
            load_engine_params(path)
        elif identifier == "Lubricator":
            from enginemodel.lubricator_parameters import load_lubricator_params
            load_lubricator_params(path)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{identifier}: model file {path} is not a text (UTF-8) file: {exc.reason} at "
                         f"byte {exc.start}") from None


def build_fmu(spec: FmuSpec, out_dir: Path, model_path: Path | None = None) -> Path:
    """Build one FMU into ``out_dir``; return the path of the ``.fmu``."""
    from pythonfmu.builder import FmuBuilder

    model_path = Path(model_path or REPO / spec.default_model).resolve()
    if str(FMU_SRC) not in sys.path:
        sys.path.insert(0, str(FMU_SRC))
    _check_model(spec.identifier, model_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"build_{spec.identifier}_") as tmp:
        stage = Path(tmp)
        resource = _stage_model(model_path, stage)
        (stage / "fmu_build.json").write_text(
            json.dumps(_manifest(spec, resource, model_path), indent=2), encoding="utf-8")
        project = [FMU_SRC / p for p in spec.packages] + [stage / "model", stage / "fmu_build.json"]
        dest = out_dir / f"{spec.identifier}.fmu"
        if str(FMU_SRC) not in sys.path:
            sys.path.insert(0, str(FMU_SRC))
        fmu = FmuBuilder.build_FMU(FMU_SRC / spec.script, dest=dest, project_files=project)
    _harden(Path(fmu))
    return Path(fmu)


def _harden(fmu: Path) -> None:
    """Patch the Linux binary inside ``fmu`` so non-Python hosts exit cleanly.

    See :mod:`fmi_support.binary` for the use-after-free in pythonfmu 0.7.0's
    library destructor that aborts ecos at exit once numpy/scipy are loaded.
    """
    from fmi_support.binary import patch_export_library

    with zipfile.ZipFile(fmu) as zf:
        entries = [(info, zf.read(info)) for info in zf.infolist()]
    target = "binaries/linux64/"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries:
            if info.filename.startswith(target) and info.filename.endswith(".so"):
                data = patch_export_library(data)
            zf.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)


_SMOKE = """
import math, sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
with tempfile.TemporaryDirectory() as tmp:
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, tmp),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="smoke")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    if "crank_speed" in vr and "p_cyl" in vr:
        fmu.setReal([vr["crank_speed"]], [12.0])
    fmu.doStep(0.0, 1e-3)
    fmu.terminate()
    fmu.freeInstance()
"""


def smoke_test(fmu: Path) -> None:
    """Instantiate, initialise and step the FMU once in a fresh process.

    Checks that the FMU runs and fills the numba cache, so that later instances
    start without compiling (seconds instead of tens of seconds).
    """
    proc = subprocess.run([sys.executable, "-c", _SMOKE, str(fmu)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{fmu.name} does not run: {proc.stderr.strip()[-2000:]}")


def build_fmus(out_dir=DEFAULT_OUT, model_path=None, engine_model=None,
               lubricator_model=None, smoke: bool = True) -> dict[str, Path]:
    """Build RingPack.fmu, Engine.fmu and Lubricator.fmu.

    Parameters
    ----------
    out_dir : path-like
        Destination directory (default ``build/fmus``).
    model_path : path-like, optional
        Ring-pack model for RingPack (default ``models/4t50mex_pack4.toml``).
    engine_model, lubricator_model : path-like, optional
        Models bundled into Engine and Lubricator (defaults: the 4T50ME-X files).
    smoke : bool
        Run each FMU once after building (:func:`smoke_test`; also warms the numba cache).

    Returns
    -------
    dict of str to pathlib.Path
        Model identifier -> FMU file.
    """
    models = {"RingPack": model_path, "Engine": engine_model, "Lubricator": lubricator_model}
    if str(FMU_SRC) not in sys.path:
        sys.path.insert(0, str(FMU_SRC))
    for spec in FMUS:      # every model file first: a bad one leaves no FMU built
        _check_model(spec.identifier, Path(models[spec.identifier] or REPO / spec.default_model).resolve())
    built = {spec.identifier: build_fmu(spec, Path(out_dir), models[spec.identifier]) for spec in FMUS}
    if smoke:
        for fmu in built.values():
            smoke_test(fmu)
    return built


def host_environment(base: dict | None = None) -> dict[str, str]:
    """Environment for a non-Python host (ecos, cosim CLI) to run these FMUs.

    Preloads this interpreter's ``libpython`` (the pythonfmu binary does not
    link it) and names this environment in ``RINGPACK_FMU_PYTHON_ENV``.
    """
    import sysconfig

    env = dict(os.environ if base is None else base)
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    libpython = Path(libdir or "", name or "")
    if libpython.is_file():
        env["LD_PRELOAD"] = " ".join(filter(None, [str(libpython), env.get("LD_PRELOAD", "")]))
    env["RINGPACK_FMU_PYTHON_ENV"] = sys.prefix
    return env


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``twin build``."""
    parser.add_argument("--model", type=Path, default=None,
                        help="ring-pack model bundled into RingPack.fmu (fixes N rings and M liner "
                             "samples; default models/4t50mex_pack4.toml)")
    parser.add_argument("--engine-model", type=Path, default=None,
                        help="engine model bundled into Engine.fmu (default models/engine_4t50mex.toml)")
    parser.add_argument("--lubricator-model", type=Path, default=None,
                        help="lubricator model bundled into Lubricator.fmu "
                             "(default models/lubricator_4t50mex.toml)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help="output directory (default build/fmus)")
    parser.add_argument("--no-smoke", dest="smoke", action="store_false",
                        help="skip running each FMU once after building (that run also warms the "
                             "numba cache)")
    return parser


def run(args: argparse.Namespace) -> int:
    """Build the FMUs; print one line per FMU; 0 on success, 1 on failure."""
    try:
        built = build_fmus(args.out, args.model, args.engine_model, args.lubricator_model,
                           getattr(args, "smoke", True))
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"twin build: error: {exc}", file=sys.stderr)
        return 1
    for name, path in built.items():
        print(f"{name:<11} {path}")
    return 0


def main(argv=None) -> int:
    """Entry point of ``python -m twin.build``."""
    parser = add_arguments(argparse.ArgumentParser(prog="twin build", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
