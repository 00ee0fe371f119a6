"""A minimal C host exits cleanly: the regression test of the pythonfmu exit crash.

The host below (instantiate, initialise, three steps, terminate, free, exit
without dlclose -- what most C++ importers do) aborted with ``free():
corrupted unsorted chunks`` with the stock pythonfmu 0.7.0 binary once numpy
and scipy were loaded (see fmi_support.binary).  With the binary as built by
twin build it must exit 0, also when it does unload the library.  Needs a C
compiler; skipped without one (ecos in test_fmu_importers covers the host side).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest

from twin.build import host_environment

HOST_C = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
typedef void *fmi2Component;
typedef struct { void (*logger)(void *, const char *, int, const char *, const char *, ...);
                 void *(*allocate)(size_t, size_t); void (*release)(void *); void *step_finished;
                 void *environment; } callbacks_t;
static void logger(void *env, const char *name, int status, const char *category, const char *msg, ...) {
    va_list ap; va_start(ap, msg); printf("[%s %d] ", name, status); vprintf(msg, ap); printf("\n"); va_end(ap);
}
int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("dlopen: %s\n", dlerror()); return 2; }
    fmi2Component (*instantiate)(const char *, int, const char *, const char *, const callbacks_t *, int, int)
        = dlsym(lib, "fmi2Instantiate");
    int (*enter)(fmi2Component) = dlsym(lib, "fmi2EnterInitializationMode");
    int (*leave)(fmi2Component) = dlsym(lib, "fmi2ExitInitializationMode");
    int (*step)(fmi2Component, double, double, int) = dlsym(lib, "fmi2DoStep");
    int (*terminate)(fmi2Component) = dlsym(lib, "fmi2Terminate");
    void (*release)(fmi2Component) = dlsym(lib, "fmi2FreeInstance");
    callbacks_t cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("native", 1, argv[2], argv[3], &cb, 0, 1);
    if (!c) return 3;
    int status = enter(c) + leave(c);
    for (int k = 0; k < 3; k++) status += step(c, k * 0.01, 0.01, 1);
    status += terminate(c);
    release(c);
    if (argc > 4) dlclose(lib);
    printf("statuses %d\n", status);
    return status;
}
"""


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the native test host (ecos covers a C++ host)")
    work = tmp_path_factory.mktemp("native")
    (work / "host.c").write_text(HOST_C)
    subprocess.run([cc, "-o", str(work / "host"), str(work / "host.c"), "-ldl"], check=True)
    return work / "host"


@pytest.mark.parametrize("unload", [False, True])
def test_native_host_exits_cleanly(host, fmus, tmp_path, unload):
    fmu = fmus["RingPack"]
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
        guid = re.search(rb'guid="([^"]+)"', zf.read("modelDescription.xml")).group(1).decode()
    args = [str(host), str(tmp_path / "binaries" / "linux64" / "RingPack.so"), guid,
            (tmp_path / "resources").as_uri()] + (["unload"] if unload else [])
    proc = subprocess.run(args, env=host_environment(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}"
    assert "statuses 0" in proc.stdout
