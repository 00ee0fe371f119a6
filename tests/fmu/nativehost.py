"""A small C host of our own (FMI 2.0 co-simulation) and a way to run it with Python hidden.

The host loads ``binaries/linux64/<id>.so`` with ``dlopen``, instantiates it with
``loggingOn`` as asked, initialises it and then follows a script on stdin::

    set  <vr> <value>          fmi2SetReal
    step <t> <h>               fmi2DoStep (prints "step <status>")
    get  <n> <vr> ... <vr>     fmi2GetReal, prints "get v1 v2 ..." (%.17g)
    geti <n> <vr> ... <vr>     fmi2GetInteger, prints "geti ..."
    getb <n> <vr> ... <vr>     fmi2GetBoolean, prints "getb ..."
    save <file>                fmi2GetFMUstate + fmi2SerializeFMUstate into <file>
                               (prints "save <status>")
    load <file>                fmi2DeSerializeFMUstate of <file>'s bytes (prints "deserialize
                               <status>"), then, if it gave a state, fmi2SetFMUstate and
                               fmi2FreeFMUstate (prints "setstate <status>")

The resource URI ``NULL`` stands for a NULL pointer.  Every logger call is printed as
``log <status> <message>``; the time from
``fmi2Instantiate`` to the end of ``fmi2ExitInitializationMode`` is printed
as ``init_s <seconds>``.  It frees the instance and exits without ``dlclose``
(what most C++ importers do), or unloads first with ``unload``.

:func:`hidden_python` wraps a command so that it runs in a private mount
namespace where the Python installations, the project's virtual environment
and the caches are empty directories, with an empty environment (``env -i``).
"""
from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

HOST_C = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
typedef void *fmi2Component;
typedef struct { void (*logger)(void *, const char *, int, const char *, const char *, ...);
                 void *(*allocate)(size_t, size_t); void (*release)(void *); void *step_finished;
                 void *environment; } callbacks_t;
static void logger(void *env, const char *name, int status, const char *category, const char *msg, ...) {
    char text[8192]; va_list ap; va_start(ap, msg); vsnprintf(text, sizeof text, msg, ap); va_end(ap);
    for (char *p = text; *p; p++) if (*p == '\n') *p = ' ';
    printf("log %d %s\n", status, text); fflush(stdout);
}
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
#define SYM(type, name) __typeof__(type) name = (__typeof__(type))dlsym(lib, #name); if (!name) { printf("missing %s\n", #name); return 2; }
int main(int argc, char **argv) {
    if (argc < 5) { fprintf(stderr, "usage: host lib.so guid resource-uri loggingOn [unload]\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    SYM(fmi2Component (*)(const char *, int, const char *, const char *, const callbacks_t *, int, int), fmi2Instantiate)
    SYM(int (*)(fmi2Component, int, double, double, int, double), fmi2SetupExperiment)
    SYM(int (*)(fmi2Component), fmi2EnterInitializationMode)
    SYM(int (*)(fmi2Component), fmi2ExitInitializationMode)
    SYM(int (*)(fmi2Component, double, double, int), fmi2DoStep)
    SYM(int (*)(fmi2Component, const unsigned *, size_t, const double *), fmi2SetReal)
    SYM(int (*)(fmi2Component, const unsigned *, size_t, double *), fmi2GetReal)
    SYM(int (*)(fmi2Component, const unsigned *, size_t, int *), fmi2GetInteger)
    SYM(int (*)(fmi2Component, const unsigned *, size_t, int *), fmi2GetBoolean)
    SYM(int (*)(fmi2Component), fmi2Terminate)
    SYM(void (*)(fmi2Component), fmi2FreeInstance)
    SYM(int (*)(fmi2Component, void **), fmi2GetFMUstate)
    SYM(int (*)(fmi2Component, void *), fmi2SetFMUstate)
    SYM(int (*)(fmi2Component, void **), fmi2FreeFMUstate)
    SYM(int (*)(fmi2Component, void *, size_t *), fmi2SerializedFMUstateSize)
    SYM(int (*)(fmi2Component, void *, char *, size_t), fmi2SerializeFMUstate)
    SYM(int (*)(fmi2Component, const char *, size_t, void **), fmi2DeSerializeFMUstate)
    callbacks_t cb = {logger, calloc, free, NULL, NULL};
    double t0 = now();
    const char *uri = strcmp(argv[3], "NULL") ? argv[3] : NULL;
    fmi2Component c = fmi2Instantiate("native", 1, argv[2], uri, &cb, 0, atoi(argv[4]));
    if (!c) { printf("instantiate failed\n"); return 3; }
    int status = fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) + fmi2EnterInitializationMode(c)
                 + fmi2ExitInitializationMode(c);
    printf("init %d\ninit_s %.6f\n", status, now() - t0);
    char cmd[16], file[4096];
    while (scanf("%15s", cmd) == 1) {
        if (!strcmp(cmd, "save") || !strcmp(cmd, "load")) {
            if (scanf("%4095s", file) != 1) return 4;
            void *state = NULL; size_t size = 0; char *bytes = NULL;
            if (!strcmp(cmd, "save")) {
                int s = fmi2GetFMUstate(c, &state);
                if (!s) s = fmi2SerializedFMUstateSize(c, state, &size);
                if (!s && (bytes = malloc(size + 1))) s = fmi2SerializeFMUstate(c, state, bytes, size);
                FILE *fh = fopen(file, "wb");
                if (!s && fh) fwrite(bytes, 1, size, fh);
                if (fh) fclose(fh);
                fmi2FreeFMUstate(c, &state);
                printf("save %d\n", s);
                status += s;
            } else {
                FILE *fh = fopen(file, "rb");
                if (!fh) return 4;
                fseek(fh, 0, SEEK_END); size = (size_t)ftell(fh); fseek(fh, 0, SEEK_SET);
                bytes = malloc(size + 1);
                if (!bytes || fread(bytes, 1, size, fh) != size) return 4;
                fclose(fh);
                printf("deserialize %d\n", fmi2DeSerializeFMUstate(c, bytes, size, &state));
                if (state) {
                    printf("setstate %d\n", fmi2SetFMUstate(c, state));
                    fmi2FreeFMUstate(c, &state);
                }
            }
            free(bytes);
        } else if (!strcmp(cmd, "set")) {
            unsigned vr; double v;
            if (scanf("%u %lf", &vr, &v) != 2) return 4;
            status += fmi2SetReal(c, &vr, 1, &v);
        } else if (!strcmp(cmd, "step")) {
            double t, h;
            if (scanf("%lf %lf", &t, &h) != 2) return 4;
            int s = fmi2DoStep(c, t, h, 1);
            printf("step %d\n", s);
            status += s;
        } else {
            size_t n; unsigned vr[1024];
            if (scanf("%zu", &n) != 1 || n > 1024) return 4;
            for (size_t k = 0; k < n; k++) if (scanf("%u", &vr[k]) != 1) return 4;
            printf("%s", cmd);
            if (!strcmp(cmd, "get")) {
                double v[1024]; status += fmi2GetReal(c, vr, n, v);
                for (size_t k = 0; k < n; k++) printf(" %.17g", v[k]);
            } else {
                int v[1024]; status += (!strcmp(cmd, "geti") ? fmi2GetInteger : fmi2GetBoolean)(c, vr, n, v);
                for (size_t k = 0; k < n; k++) printf(" %d", v[k]);
            }
            printf("\n");
        }
        fflush(stdout);
    }
    status += fmi2Terminate(c);
    fmi2FreeInstance(c);
    if (argc > 5) dlclose(lib);
    printf("statuses %d\n", status);
    return status;
}
"""


def compile_host(directory: Path) -> Path:
    """Compile the host into ``directory``; skip the test without a C compiler."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the native test host (apt-get install gcc)")
    (directory / "host.c").write_text(HOST_C)
    subprocess.run([cc, "-O1", "-o", str(directory / "host"), str(directory / "host.c"), "-ldl"], check=True)
    return directory / "host"


def unpack(fmu: Path, directory: Path) -> tuple[str, str, str]:
    """Unzip ``fmu``; return (library path, GUID, resource URI)."""
    import re

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(directory)
        xml = zf.read("modelDescription.xml")
    guid = re.search(rb'guid="([^"]+)"', xml).group(1).decode()
    identifier = re.search(rb'modelIdentifier="([^"]+)"', xml).group(1).decode()
    return str(directory / "binaries" / "linux64" / f"{identifier}.so"), guid, (directory / "resources").as_uri()


def python_directories() -> list[str]:
    """Where Python lives on this machine: interpreters, this venv, their caches, the user's cache."""
    found = {sys.prefix, sys.base_prefix, sysconfig.get_paths()["stdlib"], os.path.expanduser("~/.cache"),
             os.path.expanduser("~/.pyenv"), "/usr/lib/python3", "/usr/local/lib/python3.11"}
    for version in ("3.9", "3.10", "3.11", "3.12", "3.13"):
        found.add(f"/usr/lib/python{version}")
        found.add(f"/usr/local/lib/python{version}")
    existing = sorted(os.path.realpath(d) for d in found if os.path.isdir(d))
    return [d for d in existing if not any(d.startswith(o + "/") for o in existing if o != d)]


def namespace_reason() -> str | None:
    """Why a private mount namespace cannot be made here (None if it can)."""
    if shutil.which("unshare") is None:
        return "unshare (util-linux) is not installed"
    probe = subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"unshare -m is not permitted here (needs root or user namespaces): {probe.stderr.strip()}"
    return None


def hidden_python(command: list[str], hide: list[str] | None = None, env: dict | None = None) -> list[str]:
    """``command`` run with the Python directories covered by empty tmpfs mounts and ``env -i``.

    Parameters
    ----------
    command : list of str
        Program and arguments.
    hide : list of str, optional
        Directories to cover (default :func:`python_directories`).
    env : dict, optional
        The only environment variables the command gets.
    """
    mounts = " ".join(f"mount -t tmpfs -o size=1m none {shlex.quote(d)};" for d in (hide or python_directories()))
    assignments = [f"{k}={v}" for k, v in (env or {}).items()]
    inner = " ".join(shlex.quote(a) for a in ["env", "-i", *assignments, *command])
    return ["unshare", "-m", "--propagation", "private", "sh", "-c", f"{mounts} exec {inner}"]


#: Address space of a host process run with ``limited=True`` [bytes]: an FMU with numba needs ~3 GiB.
MEMORY_LIMIT = 8 << 30


def _limit_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_host(host: Path, fmu_dir: tuple[str, str, str], script: str = "", logging_on: bool = False,
             wrap=None, timeout: float = 300.0, unload: bool = False,
             limited: bool = False) -> subprocess.CompletedProcess:
    """Run the host on an unpacked FMU with ``script`` on stdin; ``wrap`` turns the command into another.

    ``limited``: under an address-space limit (:data:`MEMORY_LIMIT`), for hostile input, so that a
    regression fails instead of taking the machine down.
    """
    command = [str(host), *fmu_dir, "1" if logging_on else "0"] + (["unload"] if unload else [])
    if wrap is not None:
        command = wrap(command)
    return subprocess.run(command, input=script, capture_output=True, text=True, timeout=timeout,
                          preexec_fn=_limit_memory if limited else None)


def lines(proc: subprocess.CompletedProcess, tag: str) -> list[list[str]]:
    """The fields of the host's output lines that start with ``tag``."""
    return [line.split()[1:] for line in proc.stdout.splitlines() if line.split()[:1] == [tag]]
