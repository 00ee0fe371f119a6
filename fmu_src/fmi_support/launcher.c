/*
 * launcher.c -- the native entry point of this project's FMUs (FMI 2.0 co-simulation).
 *
 * `twin build` compiles this file into binaries/linux64/<modelIdentifier>.so; pythonfmu's own
 * binary (patched, see fmi_support/binary.py) sits beside it as <modelIdentifier>.pythonfmu.so.
 * Every fmi2* call is forwarded to pythonfmu's binary.  Before the first instance this launcher
 * makes sure an embedded CPython 3.11 is running, with its home set explicitly:
 *
 *  - a Python host (fmpy, ...) that already runs CPython 3.11: nothing to do; another Python
 *    version is refused with a message (pythonfmu's binary is built for 3.11);
 *  - standalone FMU (resources/python exists): the bundled libpython3.11.so.1.0 is loaded and
 *    initialised in isolated mode with home = resources/python (no environment variable, no
 *    Python installation of the machine is read);
 *  - lean FMU: the environment named by $RINGPACK_FMU_PYTHON_ENV (a venv or a prefix; the first
 *    of a ':'-separated list), else the build environment recorded in resources/python_env;
 *    its base interpreter's libpython is loaded and initialised with home = that base prefix
 *    and executable = the environment's python3.11, so the standard library and site-packages
 *    are those of that environment whatever `python3` comes first on PATH (no LD_PRELOAD,
 *    no PYTHONHOME needed).
 *
 * Messages: pythonfmu forwards log messages only with debug logging on.  The launcher always
 * asks pythonfmu for all messages and passes on those of status warning and above whatever
 * loggingOn says (debug messages only when it is on), through the host's logger callback
 * (as pythonfmu passes them: the text, '%' doubled); when an instance cannot be created the reason also goes to
 * stderr, so a host that shows nothing still tells the user what is missing.
 *
 * Resource location: fmi2Instantiate decodes fmuResourceLocation (resource_uri.c: file:///path,
 * file:/path, file://localhost/path, percent escapes, raw UTF-8) and checks the directory holds
 * the slave before pythonfmu sees it; pythonfmu 0.7.0 itself only strips "file://" and "%20"
 * and crashes the host on anything else.  pythonfmu gets the plain decoded path.  A location
 * that is not usable makes fmi2Instantiate return NULL with one message naming what is wrong.
 * The interpreter runs in UTF-8 mode, so a non-ASCII path works whatever the host's locale.
 *
 * Statuses: pythonfmu 0.7.0 returns fmi2OK from every call whose Python side does not raise
 * (raising is fmi2Fatal and destroys the instance).  The slave refuses an FMU state it cannot
 * use with a message of status fmi2Error and keeps its state; the launcher turns that into
 * the returned status: fmi2GetFMUstate and fmi2SetFMUstate return fmi2Error when the call
 * logged an error, fmi2DeSerializeFMUstate returns fmi2Error (and no state) when the state it
 * read carries a refusal (the slave's FmuState.refusal, read through the C API).  A slave that
 * logged an error while it was being built (fmi_support.slave: bad manifest, another build's
 * code in the process) is freed again and fmi2Instantiate returns NULL.
 *
 * The interpreter is never finalised by the launcher (numpy cannot be re-initialised, and the
 * libraries stay loaded until the process exits).
 */
#include <Python.h>   /* first: it defines _GNU_SOURCE (dladdr); PyConfig only, libpython is not linked */
#include <dirent.h>
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "resource_uri.h"

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h of the standard) ------------ */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#define fmi2True 1
#define fmi2False 0

#define PYTHON_SONAME "libpython3.11.so.1.0"
#define PYTHON_VERSION "3.11"
#define ENV_VAR "RINGPACK_FMU_PYTHON_ENV"
#define MESSAGE_MAX 4096

/* ---- pythonfmu's binary: the functions forwarded to ---------------------------------------- */
#define FMI_FUNCTIONS(X)                                                                          \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment)          \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset)   \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal)            \
    X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate)    \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate)                    \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives)     \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus)              \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

static struct {
    fmi2Component (*fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*fmi2FreeInstance)(fmi2Component);
    fmi2Status (*fmi2SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
    fmi2Status (*fmi2SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    fmi2Status (*fmi2EnterInitializationMode)(fmi2Component);
    fmi2Status (*fmi2ExitInitializationMode)(fmi2Component);
    fmi2Status (*fmi2Terminate)(fmi2Component);
    fmi2Status (*fmi2Reset)(fmi2Component);
    fmi2Status (*fmi2GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*fmi2GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*fmi2GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*fmi2GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
    fmi2Status (*fmi2SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*fmi2SetInteger)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
    fmi2Status (*fmi2SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
    fmi2Status (*fmi2SetString)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
    fmi2Status (*fmi2GetFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*fmi2SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*fmi2FreeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*fmi2SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*fmi2SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*fmi2DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
    fmi2Status (*fmi2GetDirectionalDerivative)(fmi2Component, const fmi2ValueReference[], size_t,
                                               const fmi2ValueReference[], size_t, const fmi2Real[],
                                               fmi2Real[]);
    fmi2Status (*fmi2SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                              const fmi2Integer[], const fmi2Real[]);
    fmi2Status (*fmi2GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t,
                                               const fmi2Integer[], fmi2Real[]);
    fmi2Status (*fmi2DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*fmi2CancelStep)(fmi2Component);
    fmi2Status (*fmi2GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
    fmi2Status (*fmi2GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
    fmi2Status (*fmi2GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer *);
    fmi2Status (*fmi2GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
    fmi2Status (*fmi2GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String *);
} F;

/* One instance as the host sees it: pythonfmu's component plus the logging proxy it writes to. */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;   /* copy of the host's callbacks */
    fmi2CallbackFunctions proxy;  /* what pythonfmu gets: proxy_logger, environment = this */
    int logging_on;               /* the host's loggingOn / fmi2SetDebugLogging */
    int instantiating;            /* collect error messages for stderr while fmi2Instantiate runs */
    fmi2Status worst;             /* the worst status pythonfmu logged since it was last reset */
    char name[256];
    char errors[MESSAGE_MAX];
} Instance;

static pthread_mutex_t setup_lock = PTHREAD_MUTEX_INITIALIZER;
static int setup_done = 0;         /* 1 ok, -1 failed (reason in setup_error) */
static char setup_error[MESSAGE_MAX];
static char fmu_root[PATH_MAX];    /* the unzipped FMU: <root>/binaries/linux64/<id>.so */
static char model_id[256];

static void fail(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(setup_error, sizeof setup_error, fmt, ap);
    va_end(ap);
    setup_done = -1;
}

static int is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int is_dir(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* <root> and <id> from this library's own path <root>/binaries/linux64/<id>.so */
static int locate_self(void) {
    Dl_info info;
    if (!dladdr((void *)&locate_self, &info) || !info.dli_fname) return 0;
    char path[PATH_MAX];
    if (!realpath(info.dli_fname, path)) snprintf(path, sizeof path, "%s", info.dli_fname);
    char *base = strrchr(path, '/');
    if (!base) return 0;
    snprintf(model_id, sizeof model_id, "%s", base + 1);
    char *dot = strstr(model_id, ".so");
    if (dot) *dot = '\0';
    *base = '\0';                                      /* <root>/binaries/linux64 */
    for (int up = 0; up < 2; up++) {
        char *slash = strrchr(path, '/');
        if (!slash) return 0;
        *slash = '\0';
    }
    snprintf(fmu_root, sizeof fmu_root, "%s", path);
    return 1;
}

/* value of `key = value` in a pyvenv.cfg / python_env file, or "" */
static void read_key(const char *file, const char *key, char *out, size_t size) {
    out[0] = '\0';
    FILE *fh = fopen(file, "r");
    if (!fh) return;
    char line[PATH_MAX + 64];
    size_t n = strlen(key);
    while (fgets(line, sizeof line, fh)) {
        char *p = line;
        while (*p == ' ' || *p == '\t') p++;
        if (strncmp(p, key, n) != 0) continue;
        p += n;
        while (*p == ' ' || *p == '\t') p++;
        if (*p != '=') continue;
        p++;
        while (*p == ' ' || *p == '\t') p++;
        p[strcspn(p, "\r\n")] = '\0';
        snprintf(out, size, "%s", p);
        break;
    }
    fclose(fh);
}

/* the base prefix of an environment: pyvenv.cfg's `home` (a bin directory) minus /bin, else itself */
static void base_prefix(const char *env, char *out, size_t size) {
    char cfg[PATH_MAX], home[PATH_MAX];
    snprintf(cfg, sizeof cfg, "%s/pyvenv.cfg", env);
    read_key(cfg, "home", home, sizeof home);
    if (!home[0]) {
        snprintf(out, size, "%s", env);
        return;
    }
    size_t n = strlen(home);
    while (n > 1 && home[n - 1] == '/') home[--n] = '\0';
    if (n > 4 && strcmp(home + n - 4, "/bin") == 0) home[n - 4] = '\0';
    snprintf(out, size, "%s", home);
}

static int find_libpython(const char *base, char *out, size_t size) {
    static const char *dirs[] = {"lib", "lib/x86_64-linux-gnu", "lib64"};
    for (size_t i = 0; i < sizeof dirs / sizeof *dirs; i++) {
        snprintf(out, size, "%s/%s/%s", base, dirs[i], PYTHON_SONAME);
        if (is_file(out)) return 1;
    }
    return 0;
}

/* Libraries of resources/python/lib/deps (e.g. libffi for ctypes): the machine's copy when it has
 * one, else the bundled file; loaded globally, so extension modules find them by soname. */
static void preload_dependencies(const char *runtime) {
    char dir[PATH_MAX], path[PATH_MAX];
    snprintf(dir, sizeof dir, "%s/lib/deps", runtime);
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.') continue;
        if (dlopen(e->d_name, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE)) continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        dlopen(path, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
    }
    closedir(d);
}

#define PYFN(name) __typeof__(&name) p_##name = (__typeof__(&name))dlsym(lib, #name)

static const char *LEAN_HINT =
    "This lean FMU runs on a CPython " PYTHON_VERSION " environment of the machine (a shared-library "
    "build with numpy and numba, e.g. the project's .venv after `make venv`): set " ENV_VAR
    "=/path/to/that/environment, or use the standalone build (`twin build --standalone`, "
    "`make fmus-standalone`), which carries its own Python";

/* Start the embedded interpreter (see the file comment); 1 on success, 0 with setup_error set. */
static int start_python(void) {
    void *lib = RTLD_DEFAULT;
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
    if (get_version) {   /* a libpython is in the process already (a Python host, or preloaded) */
        const char *v = get_version();
        int running = is_initialized && is_initialized();
        if (strncmp(v, PYTHON_VERSION ".", strlen(PYTHON_VERSION) + 1) != 0) {
            fail("%s.fmu needs CPython " PYTHON_VERSION ", but this process %s Python %.20s; run it from a "
                 "Python " PYTHON_VERSION " host or a non-Python host%s", model_id,
                 running ? "already runs" : "has loaded the library of",
                 v, running ? "" : " (is LD_PRELOAD set?)");
            return 0;
        }
        if (running) return 1;   /* a Python host: its interpreter serves the FMU */
    }

    char runtime[PATH_MAX], libpython[PATH_MAX], home[PATH_MAX], executable[PATH_MAX] = "";
    snprintf(runtime, sizeof runtime, "%s/resources/python", fmu_root);
    int standalone = is_dir(runtime);
    if (standalone) {
        snprintf(home, sizeof home, "%s", runtime);
        snprintf(libpython, sizeof libpython, "%s/lib/%s", runtime, PYTHON_SONAME);
        if (!is_file(libpython)) {
            fail("%s.fmu (standalone) is incomplete: %s is missing", model_id, libpython);
            return 0;
        }
    } else {
        char env[PATH_MAX] = "", recorded[PATH_MAX] = "", file[PATH_MAX];
        const char *named = getenv(ENV_VAR);
        snprintf(file, sizeof file, "%s/resources/python_env", fmu_root);
        read_key(file, "env", recorded, sizeof recorded);
        if (named && *named) {
            snprintf(env, sizeof env, "%.*s", (int)strcspn(named, ":"), named);
            if (!is_dir(env)) {
                fail("%s=%s: no such directory. %s", ENV_VAR, env, LEAN_HINT);
                return 0;
            }
        } else if (recorded[0] && is_dir(recorded)) {
            snprintf(env, sizeof env, "%s", recorded);
        } else {
            fail("%s.fmu found no Python: %s is not set and the build environment %s does not "
                 "exist on this machine. %s", model_id, ENV_VAR, recorded[0] ? recorded : "(none recorded)",
                 LEAN_HINT);
            return 0;
        }
        base_prefix(env, home, sizeof home);
        if (!find_libpython(home, libpython, sizeof libpython)) {
            fail("%s.fmu: %s is not a CPython " PYTHON_VERSION " environment with a shared libpython "
                 "(no %s in %s/lib). %s", model_id, env, PYTHON_SONAME, home, LEAN_HINT);
            return 0;
        }
        snprintf(executable, sizeof executable, "%s/bin/python" PYTHON_VERSION, env);
    }

    /* a libpython already in the process (e.g. preloaded) is used as it is, else ours is loaded */
    if (!dlsym(RTLD_DEFAULT, "Py_InitializeFromConfig")) {
        lib = dlopen(libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        if (!lib) {
            fail("%s.fmu cannot load %s: %s. %s", model_id, libpython, dlerror(),
                 standalone ? "The standalone FMU needs x86-64 Linux with glibc as new as the build "
                              "machine's" : LEAN_HINT);
            return 0;
        }
    }
    if (standalone) preload_dependencies(runtime);
    PYFN(PyPreConfig_InitPythonConfig);
    PYFN(PyPreConfig_InitIsolatedConfig);
    PYFN(Py_PreInitialize);
    PYFN(PyConfig_InitPythonConfig);
    PYFN(PyConfig_InitIsolatedConfig);
    PYFN(PyConfig_SetBytesString);
    PYFN(PyConfig_Clear);
    PYFN(Py_InitializeFromConfig);
    PYFN(PyStatus_Exception);
    PYFN(PyEval_SaveThread);
    if (!(p_PyPreConfig_InitPythonConfig && p_PyPreConfig_InitIsolatedConfig && p_Py_PreInitialize &&
          p_PyConfig_InitPythonConfig && p_PyConfig_InitIsolatedConfig && p_PyConfig_SetBytesString &&
          p_PyConfig_Clear && p_Py_InitializeFromConfig && p_PyStatus_Exception && p_PyEval_SaveThread)) {
        fail("%s.fmu: %s lacks the CPython " PYTHON_VERSION " initialisation API", model_id, libpython);
        return 0;
    }
    PyPreConfig preconfig;
    if (standalone)
        p_PyPreConfig_InitIsolatedConfig(&preconfig);
    else
        p_PyPreConfig_InitPythonConfig(&preconfig);
    preconfig.utf8_mode = 1;                        /* paths are UTF-8 whatever the host's locale */
    PyStatus pre = p_Py_PreInitialize(&preconfig);
    if (p_PyStatus_Exception(pre)) {
        fail("%s.fmu: Python (home %s) did not pre-initialise: %s", model_id, home,
             pre.err_msg ? pre.err_msg : "");
        return 0;
    }
    PyConfig config;
    if (standalone)
        p_PyConfig_InitIsolatedConfig(&config);     /* ignores PYTHON* variables and user site */
    else
        p_PyConfig_InitPythonConfig(&config);       /* PYTHONPATH still works, as documented */
    config.install_signal_handlers = 0;             /* the host owns SIGINT */
    config.parse_argv = 0;
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.home, home);
    if (!p_PyStatus_Exception(status) && executable[0])
        status = p_PyConfig_SetBytesString(&config, &config.executable, executable);
    if (!p_PyStatus_Exception(status))
        status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        fail("%s.fmu: Python (home %s) did not start: %s%s%s. %s", model_id, home,
             status.func ? status.func : "", status.func ? ": " : "", status.err_msg ? status.err_msg : "",
             standalone ? "" : LEAN_HINT);
        return 0;
    }
    p_PyEval_SaveThread();   /* release the GIL: pythonfmu takes it on whatever thread calls */
    return 1;
}

/* The C API the launcher uses itself: reading the refusal a deserialized state carries. */
static struct {
    int (*gil_ensure)(void);
    void (*gil_release)(int);
    void *(*get_attr)(void *, const char *);
    const char *(*as_utf8)(void *);
    void (*dec_ref)(void *);
    void (*err_clear)(void);
    void *none;
} C;

static int resolve_c_api(void) {
    *(void **)&C.gil_ensure = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    *(void **)&C.gil_release = dlsym(RTLD_DEFAULT, "PyGILState_Release");
    *(void **)&C.get_attr = dlsym(RTLD_DEFAULT, "PyObject_GetAttrString");
    *(void **)&C.as_utf8 = dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8");
    *(void **)&C.dec_ref = dlsym(RTLD_DEFAULT, "Py_DecRef");
    *(void **)&C.err_clear = dlsym(RTLD_DEFAULT, "PyErr_Clear");
    C.none = dlsym(RTLD_DEFAULT, "_Py_NoneStruct");
    if (C.gil_ensure && C.gil_release && C.get_attr && C.as_utf8 && C.dec_ref && C.err_clear && C.none) return 1;
    fail("%s.fmu: the Python in this process lacks the C API the launcher uses (PyGILState_Ensure ...)", model_id);
    return 0;
}

/* The slave's refusal of a deserialized state (FmuState.refusal) into `out`; 1 if it has one. */
static int state_refusal(fmi2FMUstate state, char *out, size_t size) {
    int gil = C.gil_ensure(), refused = 0;
    void *text = C.get_attr(state, "refusal");
    if (!text) {
        snprintf(out, size, "the state read is not an FMU state of this FMU");
        refused = 1;
    } else if (text != C.none) {
        const char *utf8 = C.as_utf8(text);
        snprintf(out, size, "%s", utf8 ? utf8 : "the state was refused (no readable reason)");
        refused = 1;
    }
    if (text) C.dec_ref(text);
    C.err_clear();
    C.gil_release(gil);
    return refused;
}

static int load_pythonfmu(void) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.pythonfmu.so", fmu_root, model_id);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fail("%s.fmu cannot load %s: %s", model_id, path, dlerror());
        return 0;
    }
#define RESOLVE(name)                                                                               \
    if (!(*(void **)&F.name = dlsym(lib, #name))) {                                               \
        fail("%s.fmu: %s lacks %s", model_id, path, #name);                                       \
        return 0;                                                                                  \
    }
    FMI_FUNCTIONS(RESOLVE)
#undef RESOLVE
    return 1;
}

static int setup(void) {
    pthread_mutex_lock(&setup_lock);
    if (setup_done == 0) {
        if (!locate_self())
            fail("the FMU launcher cannot find its own path (dladdr)");
        else if (start_python() && resolve_c_api() && load_pythonfmu())
            setup_done = 1;
    }
    pthread_mutex_unlock(&setup_lock);
    return setup_done == 1;
}

static void append(char *buffer, size_t size, const char *text) {
    size_t n = strlen(buffer);
    if (n + 2 < size) snprintf(buffer + n, size - n, "%s%s", n ? "\n" : "", text);
}

/* Pass `text` to the host's logger as the message itself, '%' doubled: hosts that format it
 * (C, C++) show the text, hosts that cannot read variadic arguments (ctypes loggers) get no
 * "%s" -- the way pythonfmu passes messages. */
static void log_text(const fmi2CallbackFunctions *host, fmi2String name, fmi2Status status,
                     fmi2String category, const char *text) {
    char escaped[2 * MESSAGE_MAX];
    size_t n = 0;
    if (!host->logger) return;   /* a host without a logger hears nothing */
    for (const char *p = text; *p && n + 2 < sizeof escaped; p++) {
        if (*p == '%') escaped[n++] = '%';
        escaped[n++] = *p;
    }
    escaped[n] = '\0';
    host->logger(host->componentEnvironment, name, status, category, escaped);
}

static void proxy_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    Instance *inst = (Instance *)env;
    char text[MESSAGE_MAX];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "", ap);
    va_end(ap);
    if (inst->instantiating && status >= fmi2Error) append(inst->errors, sizeof inst->errors, text);
    if (status > inst->worst && status <= fmi2Pending) inst->worst = status;
    if ((status >= fmi2Warning || inst->logging_on) && inst->host.logger)
        log_text(&inst->host, name, status, category, text);
}

/* ---- the FMI 2.0 API ------------------------------------------------------------------------ */
#define EXPORT __attribute__((visibility("default")))
#define INNER(c) (((Instance *)(c))->inner)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

/* fmi2Instantiate's refusal: one line to stderr and, if the host gave a logger, to it. */
static fmi2Component refuse_instance(fmi2String instanceName, const fmi2CallbackFunctions *functions,
                                     const char *reason) {
    fprintf(stderr, "[%s] %s.fmu: fmi2Instantiate failed: %s\n", instanceName ? instanceName : "?",
            model_id[0] ? model_id : "FMU", reason);
    if (functions && functions->logger)
        log_text(functions, instanceName ? instanceName : "", fmi2Error, "logStatusError", reason);
    return NULL;
}

/* The resources directory of fmuResourceLocation, checked to hold the slave pythonfmu loads
 * (slavemodule.txt and the module it names); 1, or 0 with the reason in `why`. */
static int resources_directory(const char *uri, char *out, size_t size, char *why, size_t why_size) {
    char decoded[PATH_MAX], module[256] = "", file[PATH_MAX + 300];
    if (!resource_path(uri, decoded, sizeof decoded, why, why_size)) return 0;
    if (!realpath(decoded, out) || !is_dir(out)) {
        snprintf(why, why_size, "the resources directory %.1000s of fmuResourceLocation '%.1000s' %s", decoded,
                 uri, is_file(decoded) ? "is a file, not a directory" : "does not exist");
        return 0;
    }
    (void)size;
    if (strstr(out, "%20")) {   /* pythonfmu 0.7.0 would turn it into a space */
        snprintf(why, why_size, "the resources directory %.1000s has '%%20' in its name, which pythonfmu "
                 "0.7.0 cannot take: unpack the FMU elsewhere", out);
        return 0;
    }
    snprintf(file, sizeof file, "%s/slavemodule.txt", out);
    FILE *fh = fopen(file, "r");
    if (fh) {
        if (!fgets(module, sizeof module, fh)) module[0] = '\0';
        fclose(fh);
        module[strcspn(module, "\r\n")] = '\0';
    }
    snprintf(file, sizeof file, "%s/%s.py", out, module);
    if (!module[0] || !is_file(file)) {
        snprintf(why, why_size, "fmuResourceLocation '%.1000s' is not the resources directory of %s.fmu "
                 "(no %s there)", uri, model_id, module[0] ? file + strlen(out) + 1 : "slavemodule.txt");
        return 0;
    }
    return 1;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    char resources[PATH_MAX], why[MESSAGE_MAX];
    if (!setup()) return refuse_instance(instanceName, functions, setup_error);
    if (!instanceName) return refuse_instance(instanceName, functions, "instanceName is NULL");
    if (!fmuGUID) return refuse_instance(instanceName, functions, "fmuGUID is NULL");
    if (!functions) return refuse_instance(instanceName, functions, "the callback functions are NULL");
    if (!resources_directory(fmuResourceLocation, resources, sizeof resources, why, sizeof why))
        return refuse_instance(instanceName, functions, why);
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) return refuse_instance(instanceName, functions, "out of memory");
    inst->host = *functions;
    inst->proxy = inst->host;
    inst->proxy.logger = proxy_logger;
    inst->proxy.componentEnvironment = inst;
    inst->logging_on = loggingOn;
    inst->instantiating = 1;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName);
    inst->inner = F.fmi2Instantiate(instanceName, fmuType, fmuGUID, resources, &inst->proxy, visible, fmi2True);
    if (inst->inner)   /* pythonfmu's constructor keeps the slave's messages: a call without values passes them on */
        F.fmi2GetReal(inst->inner, NULL, 0, NULL);
    inst->instantiating = 0;
    if (inst->inner && inst->errors[0]) {   /* the slave could not be built: it said why */
        F.fmi2FreeInstance(inst->inner);
        inst->inner = NULL;
    }
    if (!inst->inner) {
        fprintf(stderr, "[%s] %s.fmu: fmi2Instantiate failed: %s\n", inst->name, model_id,
                inst->errors[0] ? inst->errors : "(pythonfmu gave no reason)");
        free(inst);
        return NULL;
    }
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    F.fmi2FreeInstance(INNER(c));
    free(c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    ((Instance *)c)->logging_on = loggingOn;   /* warnings and errors pass whatever the host says */
    return F.fmi2SetDebugLogging(INNER(c), fmi2True, nCategories, categories);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    return F.fmi2SetupExperiment(INNER(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return F.fmi2EnterInitializationMode(INNER(c)); }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return F.fmi2ExitInitializationMode(INNER(c)); }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return F.fmi2Terminate(INNER(c)); }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { return F.fmi2Reset(INNER(c)); }

#define GETSET(Name, T)                                                                             \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T value[]) { \
        return F.fmi2Get##Name(INNER(c), vr, n, value);                                            \
    }                                                                                              \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t n,      \
                                    const T value[]) {                                             \
        return F.fmi2Set##Name(INNER(c), vr, n, value);                                            \
    }
GETSET(Real, fmi2Real)
GETSET(Integer, fmi2Integer)
GETSET(Boolean, fmi2Boolean)
GETSET(String, fmi2String)

/* fmi2Error for a call pythonfmu reported as fmi2OK while the slave logged an error (set
 * inst->worst = fmi2OK before the call). */
static fmi2Status with_logged(const Instance *inst, fmi2Status status) {
    return status == fmi2OK && inst->worst >= fmi2Error ? fmi2Error : status;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *inst = (Instance *)c;
    if (!s) return fmi2Error;
    inst->worst = fmi2OK;
    fmi2Status status = with_logged(inst, F.fmi2GetFMUstate(INNER(c), s));
    if (status == fmi2Error && *s) {   /* the slave could not take its state: no half state returned */
        F.fmi2FreeFMUstate(INNER(c), s);
        *s = NULL;
    }
    return status;
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *inst = (Instance *)c;
    if (!s) {
        log_text(&inst->host, inst->name, fmi2Error, "logStatusError", "fmi2SetFMUstate: the FMU state is NULL");
        return fmi2Error;
    }
    inst->worst = fmi2OK;
    return with_logged(inst, F.fmi2SetFMUstate(INNER(c), s));
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    if (!s || !*s) return fmi2OK;   /* FMI 2.0: a NULL state is ignored */
    fmi2Status status = F.fmi2FreeFMUstate(INNER(c), s);
    *s = NULL;
    return status;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    return F.fmi2SerializedFMUstateSize(INNER(c), s, size);
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    return F.fmi2SerializeFMUstate(INNER(c), s, bytes, size);
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *s) {
    Instance *inst = (Instance *)c;
    char reason[MESSAGE_MAX], text[MESSAGE_MAX + 64];
    if (!s || (!bytes && size)) return fmi2Error;
    fmi2Status status = F.fmi2DeSerializeFMUstate(INNER(c), bytes ? bytes : "", size, s);
    if (status != fmi2OK || !*s || !state_refusal(*s, reason, sizeof reason)) return status;
    F.fmi2FreeFMUstate(INNER(c), s);
    *s = NULL;
    snprintf(text, sizeof text, "fmi2DeSerializeFMUstate: %s", reason);
    log_text(&inst->host, inst->name, fmi2Error, "logStatusError", text);
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                               fmi2Real dz[]) {
    return F.fmi2GetDirectionalDerivative(INNER(c), u, nu, z, nz, dv, dz);
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real value[]) {
    return F.fmi2SetRealInputDerivatives(INNER(c), vr, n, order, value);
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real value[]) {
    return F.fmi2GetRealOutputDerivatives(INNER(c), vr, n, order, value);
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    return F.fmi2DoStep(INNER(c), t, h, noSetPrior);
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return F.fmi2CancelStep(INNER(c)); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    return F.fmi2GetStatus(INNER(c), k, v);
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    return F.fmi2GetRealStatus(INNER(c), k, v);
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    return F.fmi2GetIntegerStatus(INNER(c), k, v);
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    return F.fmi2GetBooleanStatus(INNER(c), k, v);
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    return F.fmi2GetStringStatus(INNER(c), k, v);
}
