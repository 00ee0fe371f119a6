"""``twin build --standalone``: FMUs that carry their own CPython 3.11 runtime.

A standalone FMU is the lean FMU of :mod:`twin.build` plus, below
``resources/python`` (a Python prefix), everything its slave needs at run time:

* ``lib/libpython3.11.so.1.0`` of the build interpreter (stripped of symbols);
* the standard library ``lib/python3.11`` and ``lib-dynload``, without the
  test suite, IDLE, Tk, ensurepip, lib2to3, ``config-3.11`` (``libpython.a``)
  and the other parts :data:`STDLIB_EXCLUDED` names;
* ``lib/python3.11/site-packages``: the distributions the slave imports and
  nothing else (RingPack: numpy, numba, llvmlite; Engine and Lubricator: numpy;
  scipy is not bundled, numba only probes it), from their installed file
  lists, without tests, headers and caches;
* ``lib/deps``: the shared libraries outside glibc and the C++ runtime that the
  slave's extension modules load (e.g. ``libffi.so.8`` for ctypes); the
  launcher loads the machine's copy if it has one, else the bundled one;
* bytecode compiled with ``unchecked-hash`` (valid wherever the FMU is
  unpacked, nothing is written at run time);

and, when the slave imports numba, the compiled kernels
(``resources/numba_cache``, :mod:`ringpack._jit`'s content-addressed cache of
exactly the bundled solver sources).  What the slave imports and loads is not
guessed: :func:`probe` runs the lean FMU's slave in a fresh interpreter
(instantiate, initialise, two steps) and reports
``sys.modules`` and the shared objects mapped into the process.

The launcher (``fmi_support/launcher.c``) finds ``resources/python`` and starts
that runtime in isolated mode with its home there, so the FMU runs on an
x86-64 Linux machine with glibc as new as the build machine's, libstdc++ and no
Python, with no environment variable set.
"""
from __future__ import annotations

import compileall
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from fmi_support.binary import soname

__all__ = ["probe", "Probe", "runtime_tree", "make_standalone", "STDLIB_EXCLUDED"]

#: Top-level entries of the standard library that no FMU uses.
STDLIB_EXCLUDED = frozenset((
    "test", "idlelib", "tkinter", "turtledemo", "turtle.py", "ensurepip", "lib2to3", "pydoc_data",
    "site-packages", "__pycache__", "venv", "distutils", "config-3.11-x86_64-linux-gnu", "LICENSE.txt"))
#: Extension modules of lib-dynload that no FMU uses (tests, Tk).
DYNLOAD_EXCLUDED = re.compile(r"^(_test|_ctypes_test|_xxtestfuzz|xxlimited|xxsubtype|_tkinter)")
#: Directories of bundled packages that are not needed at run time.
PACKAGE_DIRS_EXCLUDED = frozenset(("tests", "test", "__pycache__", "include"))
#: File suffixes of bundled packages that are not needed at run time.
SUFFIXES_EXCLUDED = (".pyc", ".pyi", ".pxd", ".pyx", ".h", ".c", ".cpp", ".hpp", ".f", ".f90")
#: Libraries every target machine has: glibc and the C++ runtime (pythonfmu's binary needs it).
SYSTEM_LIBRARIES = re.compile(r"^(ld-linux[-\w]*|libc|libm|libmvec|libpthread|libdl|librt|libutil|libresolv|"
                              r"libnsl|libanl|libstdc\+\+|libgcc_s)\.so")
#: Distributions that are never bundled: pythonfmu ships its own copy in resources/.
NOT_BUNDLED = frozenset(("pythonfmu",))
#: Top-level modules that are imported only to see whether they are there (numba probes scipy's
#: version, YAML for .numba_config.yaml, colorama for coloured errors; setuptools' pkg_resources
#: by entry-point scans).  They are not bundled, and the probe run hides them, so a slave that
#: really needs one fails the build instead of the user's run.
OPTIONAL = ("scipy", "yaml", "colorama", "pkg_resources", "setuptools", "_distutils_hack")

_PROBE = r"""
import importlib.abc, inspect, json, os, sys
resources, hidden = sys.argv[1], set(sys.argv[2].split(","))

class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in hidden:
            raise ModuleNotFoundError(f"No module named {name!r} (not bundled)", name=name)
        return None

sys.meta_path.insert(0, Hide())
sys.path.insert(0, resources)
module = open(os.path.join(resources, "slavemodule.txt")).read().strip()
mod = __import__(module)
from pythonfmu import Fmi2Slave
cls = next(c for c in vars(mod).values() if inspect.isclass(c) and issubclass(c, Fmi2Slave)
           and c.__module__ == module and not inspect.isabstract(c))
slave = cls(instance_name="probe", resources=resources, visible=False)
if getattr(slave, "broken", None):
    raise SystemExit(slave.broken)
slave.setup_experiment(0.0)
slave.enter_initialization_mode()
slave.exit_initialization_mode()
if slave.init_error:
    raise SystemExit(slave.init_error)
names = {v.name: i for i, v in enumerate(slave.variables)}
for k in range(2):
    if "crank_speed" in names:
        slave.set_real([names["crank_speed"], names["crank_angle"]], [12.0, 12.0 * k * 1e-3])
    if not slave.do_step(k * 1e-3, 1e-3):
        raise SystemExit(f"probe step {k} failed: {[m.msg for m in slave.log_queue[-2:]]}")
modules = {name: getattr(m, "__file__", None) for name, m in list(sys.modules.items())}
maps = sorted({line.split()[-1] for line in open("/proc/self/maps") if ".so" in line.split()[-1]})
print(json.dumps({"modules": modules, "maps": maps}))
"""


@dataclass(frozen=True)
class Probe:
    """What a slave imported and loaded when run once.

    Parameters
    ----------
    modules : dict of str to str or None
        ``sys.modules`` names and their files.
    libraries : tuple of str
        Shared objects mapped into the process (absolute paths).
    """

    modules: dict
    libraries: tuple


def probe(fmu: Path) -> Probe:
    """Run the slave of a (lean) FMU once in a fresh interpreter and report what it used.

    The :data:`OPTIONAL` modules are hidden from that run: they are not bundled.

    Raises
    ------
    RuntimeError
        The slave failed; the message carries its error.
    """
    with tempfile.TemporaryDirectory(prefix="probe_") as tmp:
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(tmp)
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        proc = subprocess.run([sys.executable, "-c", _PROBE, str(Path(tmp) / "resources"), ",".join(OPTIONAL)],
                              capture_output=True, text=True, env=env, cwd=tmp)
    if proc.returncode != 0:
        raise RuntimeError(f"{fmu.name}: the probe run failed: {(proc.stderr or proc.stdout).strip()[-2000:]}")
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    return Probe(data["modules"], tuple(data["maps"]))


def _purelib() -> Path:
    return Path(sysconfig.get_paths()["purelib"]).resolve()


def _distributions(used: Probe) -> list[metadata.Distribution]:
    """Installed distributions whose modules the probe imported from site-packages."""
    site = _purelib()
    tops = {name.split(".")[0] for name, file in used.modules.items()
            if file and Path(file).resolve().is_relative_to(site)} - set(OPTIONAL)
    by_top = metadata.packages_distributions()
    names = sorted({d for top in tops for d in by_top.get(top, ())} - NOT_BUNDLED)
    return [metadata.distribution(n) for n in names]


def _package_files(dist: metadata.Distribution) -> list[tuple[Path, str]]:
    """(source, path below site-packages) of a distribution's run-time files."""
    site = _purelib()
    out = []
    for entry in dist.files or ():
        source = Path(dist.locate_file(entry)).resolve()
        if not source.is_file() or not source.is_relative_to(site):
            continue
        rel = source.relative_to(site)
        if set(rel.parts[:-1]) & PACKAGE_DIRS_EXCLUDED or rel.suffix in SUFFIXES_EXCLUDED:
            continue
        out.append((source, rel.as_posix()))
    return out


def _stdlib_files() -> list[tuple[Path, str]]:
    """(source, path below lib/python3.11) of the standard library kept."""
    root = Path(sysconfig.get_paths()["stdlib"]).resolve()
    out = []
    for top in sorted(root.iterdir()):
        if top.name in STDLIB_EXCLUDED:
            continue
        files = [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file())
        for f in files:
            rel = f.relative_to(root)
            if "__pycache__" in rel.parts or set(rel.parts[:-1]) & {"test", "tests", "idle_test"}:
                continue
            if rel.parts[0] == "lib-dynload" and DYNLOAD_EXCLUDED.match(f.name):
                continue
            if f.suffix in (".pyc", ".exe"):
                continue
            out.append((f, rel.as_posix()))
    return out


def _libpython(used: Probe) -> Path:
    name = sysconfig.get_config_var("INSTSONAME")
    for lib in used.libraries:
        if Path(lib).name == name:
            return Path(lib)
    candidate = Path(sysconfig.get_config_var("LIBDIR") or "", name or "")
    if candidate.is_file():
        return candidate
    raise RuntimeError(f"no {name} found: the standalone build needs a CPython built with --enable-shared")


def _dependencies(used: Probe, bundled_roots: list[Path], libpython: Path) -> list[Path]:
    """Shared libraries the slave loaded that the bundle does not contain and a machine may lack."""
    out = []
    for lib in used.libraries:
        path = Path(lib)
        if not path.is_file() or path.resolve() == libpython.resolve() or SYSTEM_LIBRARIES.match(path.name):
            continue
        if any(path.resolve().is_relative_to(r) for r in bundled_roots):
            continue
        out.append(path)
    return out


def _strip(source: Path, target: Path) -> None:
    """Copy a shared library without its symbol tables (``strip``), or as it is without strip."""
    strip = shutil.which("strip")
    if strip and subprocess.run([strip, "--strip-unneeded", "-o", str(target), str(source)],
                                capture_output=True).returncode == 0:
        return
    shutil.copy2(source, target)


def runtime_tree(used: Probe, target: Path) -> dict:
    """Write the runtime a probed slave needs below ``target`` (the ``resources/python`` prefix).

    Returns
    -------
    dict
        What was bundled: Python version, distributions with versions, system libraries.
    """
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    lib = target / "lib"
    stdlib = lib / version
    site = stdlib / "site-packages"
    for source, rel in _stdlib_files():
        dest = stdlib / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        if rel.startswith("lib-dynload/"):
            _strip(source, dest)
        else:
            shutil.copy2(source, dest)
    dists = _distributions(used)
    for dist in dists:
        for source, rel in _package_files(dist):
            dest = site / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest)
    libpython = _libpython(used)
    _strip(libpython, lib / libpython.name)
    roots = [_purelib(), Path(sysconfig.get_paths()["stdlib"]).resolve()]
    deps = _dependencies(used, roots, libpython)
    if deps:
        (lib / "deps").mkdir()
        for dep in deps:   # under its soname: extension modules ask for that name
            shutil.copy2(dep.resolve(), lib / "deps" / soname(dep.read_bytes(), dep.name))
    compileall.compile_dir(str(stdlib), quiet=2, workers=1,
                           invalidation_mode=compileall.py_compile.PycInvalidationMode.UNCHECKED_HASH)
    return {"python": sys.version.split()[0], "distributions": {d.metadata["Name"]: d.version for d in dists},
            "system_libraries": sorted(p.name for p in (lib / "deps").glob("*")) if deps else []}


def _numba_cache(used: Probe, resources: Path) -> str | None:
    """Copy the compiled kernels of the bundled solver into ``resources/numba_cache``; their digest."""
    if "numba" not in used.modules or "ringpack._jit" not in used.modules:
        return None
    from ringpack import _jit

    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    proc = subprocess.run([sys.executable, "-m", "ringpack.warmup"], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"ringpack.warmup failed: {proc.stderr.strip()[-2000:]}")
    digest = _jit._package_digest(str(resources / "ringpack"))
    source = Path(_jit.cache_dir()) / digest
    if not source.is_dir():
        raise RuntimeError(f"no numba cache {source} for the bundled solver sources (digest {digest})")
    shutil.copytree(source, resources / "numba_cache" / digest)
    return digest


def make_standalone(fmu: Path) -> dict:
    """Turn a lean FMU built by :func:`twin.build.build_fmu` into a standalone one, in place.

    Returns
    -------
    dict
        The ``standalone`` record added to ``resources/fmu_build.json``.
    """
    used = probe(fmu)
    with tempfile.TemporaryDirectory(prefix="standalone_") as tmp:
        stage = Path(tmp)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(stage)
        resources = stage / "resources"
        (resources / "python_env").unlink(missing_ok=True)   # the runtime is inside
        record = runtime_tree(used, resources / "python")
        record["numba_cache"] = _numba_cache(used, resources)
        compileall.compile_dir(str(resources), quiet=2, workers=1, rx=re.compile(r"/resources/python/"),
                               invalidation_mode=compileall.py_compile.PycInvalidationMode.UNCHECKED_HASH)
        manifest = json.loads((resources / "fmu_build.json").read_text(encoding="utf-8"))
        manifest["standalone"] = record
        manifest.pop("python_env", None)
        (resources / "fmu_build.json").write_text(json.dumps(manifest, indent=2), encoding="utf-8")
        tmp_fmu = fmu.with_suffix(".fmu.tmp")
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
            for path in sorted(p for p in stage.rglob("*") if p.is_file()):
                info = zipfile.ZipInfo.from_file(path, path.relative_to(stage).as_posix())
                info.compress_type = zipfile.ZIP_DEFLATED
                with open(path, "rb") as fh:
                    zf.writestr(info, fh.read(), compresslevel=6)
        tmp_fmu.replace(fmu)
    return record
