"""``twin build``: package RingPack, Engine and Lubricator as FMI 2.0 co-simulation FMUs.

Each FMU is built by pythonfmu from its slave script in ``fmu_src/`` with the
packages it needs (``fmi_support``, ``ringpack``, ``enginemodel``), its model
file (bundled as the default of the ``model_file`` parameter; N rings and M
liner samples of RingPack are fixed by it) and a build manifest
``resources/fmu_build.json`` (model file and its sha256, solver version and the
sha256 of the bundled sources -- all three part of the GUID --, Python and
package versions, the build environment, see :mod:`fmi_support.embed`).  The
modelDescription is completed by the slave's ``to_xml``
(:mod:`fmi_support.xmldesc`).  After packing, ``binaries/linux64/<id>.so``
becomes the launcher compiled from ``fmi_support/launcher.c`` (it starts the
embedded CPython with its home set), pythonfmu's binary moves beside it,
patched so that non-Python hosts exit cleanly (:mod:`fmi_support.binary`), the
other platforms' stock binaries are dropped, and each FMU is run once in a
fresh process (which also fills the numba cache).  ``--standalone`` also
bundles the Python runtime (:mod:`twin.standalone`).

Usage: ``python -m twin build [--model models/4t50mex_pack4.toml] [--out build/fmus] [--standalone]``.
"""
from __future__ import annotations

import argparse
import functools
import hashlib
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
           "DEFAULT_OUT", "DEFAULT_STANDALONE_OUT", "host_environment", "compile_launcher", "tree_sha256"]

REPO = Path(__file__).resolve().parents[1]
FMU_SRC = REPO / "fmu_src"
DEFAULT_OUT = REPO / "build" / "fmus"
DEFAULT_STANDALONE_OUT = REPO / "build" / "fmus-standalone"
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


def tree_sha256(root: Path, files=None) -> str:
    """sha256 over the files below ``root`` (relative path and content, sorted by path).

    Parameters
    ----------
    root : pathlib.Path
        Directory.
    files : iterable of pathlib.Path, optional
        The files to hash (default: every file below ``root``, ``__pycache__`` excluded).
    """
    root = Path(root)
    if files is None:
        files = (p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    h = hashlib.sha256()
    for path in sorted(Path(f) for f in files):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _sources_sha256(spec: FmuSpec) -> str:
    """sha256 of the Python sources an FMU bundles (its slave script and packages)."""
    files = [FMU_SRC / spec.script] + [p for pkg in spec.packages for p in (FMU_SRC / pkg).rglob("*.py")]
    return tree_sha256(FMU_SRC, files)


def _manifest(spec: FmuSpec, model_resource: str, model_path: Path, stage: Path) -> dict:
    from ringpack import __version__ as solver_version

    versions = {}
    for name in _PACKAGES_RECORDED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"model_identifier": spec.identifier, "model_file": model_resource,
            "model_source": str(model_path), "model_sha256": tree_sha256(stage / "model"),
            "solver_version": f"ringpack {solver_version}", "source_sha256": _sources_sha256(spec),
            "python_version": platform.python_version(), "python_env": sys.prefix,
            "python_base": sys.base_prefix, "packages": versions}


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


def build_fmu(spec: FmuSpec, out_dir: Path, model_path: Path | None = None, standalone: bool = False) -> Path:
    """Build one FMU into ``out_dir``; return the path of the ``.fmu``.

    ``standalone`` adds the CPython runtime, the packages the slave imports and
    the compiled numba kernels (:mod:`twin.standalone`).
    """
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
            json.dumps(_manifest(spec, resource, model_path, stage), indent=2), encoding="utf-8")
        project = [FMU_SRC / p for p in spec.packages] + [stage / "model", stage / "fmu_build.json"]
        dest = out_dir / f"{spec.identifier}.fmu"
        if str(FMU_SRC) not in sys.path:
            sys.path.insert(0, str(FMU_SRC))
        fmu = FmuBuilder.build_FMU(FMU_SRC / spec.script, dest=dest, project_files=project)
    _finish(Path(fmu), spec.identifier, {"resources/python_env": _python_env().encode()})
    if standalone:
        from twin.standalone import make_standalone

        make_standalone(Path(fmu))
    return Path(fmu)


LAUNCHER_SOURCE = FMU_SRC / "fmi_support" / "launcher.c"
#: Every C source of the launcher (compiled together; resource_uri.h lies beside them).
LAUNCHER_SOURCES = (LAUNCHER_SOURCE, FMU_SRC / "fmi_support" / "resource_uri.c")


@functools.lru_cache(maxsize=1)
def compile_launcher() -> bytes:
    """The FMU launcher (``fmi_support/launcher.c``) compiled for this machine, as bytes.

    Built against this interpreter's ``Python.h`` (for ``PyConfig``); it does not
    link libpython, it loads one at run time.  Needs a C compiler (``$CC``, ``cc``
    or ``gcc``).
    """
    import sysconfig

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise RuntimeError("twin build needs a C compiler for the FMU launcher (fmi_support/launcher.c): "
                           "apt-get install gcc, or set CC")
    include = sysconfig.get_paths()["include"]
    with tempfile.TemporaryDirectory(prefix="launcher_") as tmp:
        target = Path(tmp) / "launcher.so"
        proc = subprocess.run([cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall",
                               "-Wno-format-truncation", "-o", str(target), *map(str, LAUNCHER_SOURCES),
                               f"-I{include}", "-ldl", "-lpthread"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {LAUNCHER_SOURCE.name} failed: {proc.stderr.strip()[-2000:]}")
        return target.read_bytes()


def _python_env() -> str:
    """``resources/python_env`` of a lean FMU: the build environment the launcher falls back to."""
    import sysconfig

    libpython = Path(sysconfig.get_config_var("LIBDIR") or "", sysconfig.get_config_var("INSTSONAME") or "")
    return (f"# Python environment recorded by twin build (used when $RINGPACK_FMU_PYTHON_ENV is unset)\n"
            f"env = {sys.prefix}\nbase = {sys.base_prefix}\nlibpython = {libpython}\n"
            f"version = {platform.python_version()}\n")


def _finish(fmu: Path, identifier: str, extra: dict[str, bytes]) -> None:
    """Rewrite the FMU pythonfmu packed: launcher, patched pythonfmu binary, linux64 only, ``extra`` files.

    ``binaries/linux64/<id>.so`` becomes the launcher (:data:`LAUNCHER_SOURCE`),
    pythonfmu's binary moves to ``<id>.pythonfmu.so`` with the exit-crash fix of
    :mod:`fmi_support.binary` (a use-after-free in pythonfmu 0.7.0's library
    destructor aborts C hosts at exit once numpy/scipy are loaded).  pythonfmu
    also packs its stock Windows (and macOS) binaries; they are not patched,
    carry no launcher and look for a Linux build environment, so they are left
    out: an FMU lists only the platform it runs on.  ``extra`` maps archive
    names to contents (the lean FMU's ``resources/python_env``, the standalone
    runtime).
    """
    from fmi_support.binary import patch_export_library

    with zipfile.ZipFile(fmu) as zf:
        entries = [(info, zf.read(info)) for info in zf.infolist()]
    binary = f"binaries/linux64/{identifier}.so"
    if not any(info.filename == binary for info, _ in entries):
        import pythonfmu

        fmu.unlink()   # no FMU that cannot load is left behind
        raise RuntimeError(
            f"pythonfmu packed no {binary} into {fmu.name}: the pythonfmu this process imported "
            f"({Path(pythonfmu.__file__).parent}) has no Linux binary. An FMU instantiated in this process "
            "puts its own copy of pythonfmu (without the build binaries) first on sys.path; build the FMUs "
            "in a process that has not run one, e.g. `python -m twin build`")
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries:
            if info.filename.startswith("binaries/") and not info.filename.startswith("binaries/linux64/"):
                continue
            if info.filename == binary:
                zf.writestr(f"binaries/linux64/{identifier}.pythonfmu.so", patch_export_library(data))
                launcher = zipfile.ZipInfo(binary, date_time=info.date_time)
                launcher.external_attr = 0o755 << 16
                zf.writestr(launcher, compile_launcher(), compress_type=zipfile.ZIP_DEFLATED)
                continue
            zf.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
        for name, data in extra.items():
            zf.writestr(name, data)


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


def build_fmus(out_dir=None, model_path=None, engine_model=None,
               lubricator_model=None, smoke: bool = True, standalone: bool = False,
               progress: bool = False) -> dict[str, Path]:
    """Build RingPack.fmu, Engine.fmu and Lubricator.fmu.

    Parameters
    ----------
    out_dir : path-like, optional
        Destination directory (default ``build/fmus``, ``build/fmus-standalone`` standalone).
    model_path : path-like, optional
        Ring-pack model for RingPack (default ``models/4t50mex_pack4.toml``).
    engine_model, lubricator_model : path-like, optional
        Models bundled into Engine and Lubricator (defaults: the 4T50ME-X files).
    smoke : bool
        Run each FMU once after building (:func:`smoke_test`; also warms the numba cache).
    standalone : bool
        Bundle the Python runtime (:mod:`twin.standalone`): no Python needed where they run.
    progress : bool
        A progress bar on stderr (tqdm; off when stderr is not a terminal): one tick per FMU built
        and per smoke test.

    Returns
    -------
    dict of str to pathlib.Path
        Model identifier -> FMU file.
    """
    models = {"RingPack": model_path, "Engine": engine_model, "Lubricator": lubricator_model}
    out_dir = Path(out_dir or (DEFAULT_STANDALONE_OUT if standalone else DEFAULT_OUT))
    if str(FMU_SRC) not in sys.path:
        sys.path.insert(0, str(FMU_SRC))
    for spec in FMUS:      # every model file first: a bad one leaves no FMU built
        _check_model(spec.identifier, Path(models[spec.identifier] or REPO / spec.default_model).resolve())
    from tqdm import tqdm

    with tqdm(total=len(FMUS) * (2 if smoke else 1), desc="build", unit="step", leave=False,
              disable=True if not progress else None) as bar:
        built = {}
        for spec in FMUS:
            bar.set_postfix_str(f"{spec.identifier}.fmu")
            built[spec.identifier] = build_fmu(spec, out_dir, models[spec.identifier], standalone)
            bar.update()
        for fmu in built.values() if smoke else ():
            bar.set_postfix_str(f"running {fmu.name} once")
            smoke_test(fmu)
            bar.update()
    return built


def host_environment(base: dict | None = None) -> dict[str, str]:
    """Environment for a non-Python host (ecos, cosim CLI) to run the lean FMUs with this interpreter.

    Names this environment in ``RINGPACK_FMU_PYTHON_ENV``; the FMU's launcher
    loads its libpython and sets the interpreter's home itself (no ``LD_PRELOAD``,
    no ``PYTHONHOME``).  Without the variable a lean FMU uses the environment it
    was built in; a standalone FMU needs neither.
    """
    env = dict(os.environ if base is None else base)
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
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default build/fmus, build/fmus-standalone with --standalone)")
    parser.add_argument("--standalone", action="store_true",
                        help="bundle CPython 3.11, the packages each FMU imports and the compiled numba "
                             "kernels: the FMUs then run where no Python is installed")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-smoke", dest="smoke", action="store_false",
                        help="skip running each FMU once after building (that run also warms the "
                             "numba cache)")
    return parser


def run(args: argparse.Namespace) -> int:
    """Build the FMUs; print one line per FMU; 0 on success, 1 on failure."""
    try:
        built = build_fmus(args.out, args.model, args.engine_model, args.lubricator_model,
                           getattr(args, "smoke", True), getattr(args, "standalone", False),
                           progress=not getattr(args, "no_progress", False))
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"twin build: error: {exc}", file=sys.stderr)
        return 1
    for name, path in built.items():
        print(f"{name:<11} {path}  ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


def main(argv=None) -> int:
    """Entry point of ``python -m twin.build``."""
    parser = add_arguments(argparse.ArgumentParser(prog="twin build", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
