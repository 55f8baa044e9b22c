/* The C loader in each pantocat FMU's binary (see fmus/native/loader.py, which compiles it).
 *
 * fmus/native/loader.py compiles this file with a generated header, pantocat_build.h, that
 * defines
 *   PANTOCAT_N_FUNCS                 the number of fmi2* functions of pythonfmu's binary
 *   PANTOCAT_FUNCS(X)                X(name, index) for each of them (index into
 *                                    pantocat_fwd, alphabetical)
 *   PANTOCAT_FORWARDED(X)            X(name, index) for those only forwarded (an indirect
 *                                    jump each, x86-64)
 *   PANTOCAT_REAL                    file name of pythonfmu's binary beside this one
 *   PANTOCAT_BUILD_VERSION           "3.11": the Python version the FMU was built with
 *   PANTOCAT_BUILD_PYTHON            the building interpreter (for the messages)
 *   PANTOCAT_BUILD_HOME, PANTOCAT_BUILD_PATH, PANTOCAT_BUILD_LIB
 *                                    its sys.base_prefix, sys.path (':'-joined) and libpython
 *   PANTOCAT_PACKAGES                "numpy and scipy": what the FMU's Python must have
 *   PANTOCAT_PROBE                   the Python program that reports an interpreter's
 *                                    version, prefix, sys.path, libpython and missing packages
 *
 * In a process without a Python runtime (a C/C++ host), the first fmi2Instantiate finds a
 * Python, in this order:
 *   1. the interpreter named by the environment variable PANTOCAT_FMU_PYTHON (when set, it
 *      must work: no other is tried);
 *   2. the building interpreter, if its prefix, sys.path folders and libpython still exist;
 *   3. "python3" on PATH, if it is Python PANTOCAT_BUILD_VERSION with PANTOCAT_PACKAGES and a
 *      shared libpython.
 * It sets PYTHONHOME (unless set) and puts that Python's sys.path in front of PYTHONPATH,
 * loads its libpython with RTLD_GLOBAL (numpy's extension modules need its symbols too) and
 * then pythonfmu's binary. When none is found, fmi2Instantiate logs one line saying why and
 * what is needed through the host's logger (fmi2Error, category "logStatusError") and returns
 * NULL. In a Python host the runtime is there: only pythonfmu's binary is loaded.
 *
 * fmi2GetReal / fmi2SetReal answer in C for the exchange variables an adapter registered with
 * pantocat_register during fmi2Instantiate (the values block of fmus/adapter/values.py; fmi2Reset takes
 * the new adapter object's block, fmi2FreeInstance forgets it). Everything else, and every
 * call while the block is inactive, is forwarded.
 *
 * At process exit the loader runs pythonfmu's finalizePythonInterpreter before pythonfmu's own
 * exit handlers (see order_exit: pythonfmu 0.7.0's binary otherwise writes into freed memory
 * at every exit).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "pantocat_build.h"

extern char **environ;

#define NAME_OF(name, index) #name,
static const char *names[PANTOCAT_N_FUNCS] = {PANTOCAT_FUNCS(NAME_OF)};
#define INDEX_OF(name, index) I_##name = index,
enum { PANTOCAT_FUNCS(INDEX_OF) };

/* Every entry answers fmi2Error until pythonfmu's binary is loaded (and for a function it
   lacks): a host that calls on after a failed fmi2Instantiate gets an error, not a crash. */
static int unavailable(void) { return 3; /* fmi2Error */ }
__attribute__((visibility("hidden"))) void *pantocat_fwd[PANTOCAT_N_FUNCS] = {
    [0 ... PANTOCAT_N_FUNCS - 1] = (void *)unavailable};

#define FORWARD(name, index)                                                               \
    __asm__(".globl " #name "\n.type " #name ",@function\n" #name ":\n"                    \
            "\tjmp *pantocat_fwd+8*" #index "(%rip)\n");
PANTOCAT_FORWARDED(FORWARD)

/* The exchange values an adapter shares (fmus/adapter/values.py: class Spec has this layout). */
#define PANTOCAT_FAST_MAX 32
typedef struct {
    int active, n;
    unsigned int vr[PANTOCAT_FAST_MAX];
    int kind[PANTOCAT_FAST_MAX]; /* 0 input, 1 output, 2 spring output */
    double *ptr[PANTOCAT_FAST_MAX];
    double *spring_head, *spring_wire;
    double spring_gain;
} pantocat_fast;

static __thread pantocat_fast *pending;
#define TABLE_MAX 256
static void *table_comp[TABLE_MAX];
static pantocat_fast *table_fast[TABLE_MAX];
static int table_n;
static pthread_mutex_t table_lock = PTHREAD_MUTEX_INITIALIZER;

__attribute__((visibility("default"))) int pantocat_register(pantocat_fast *spec) {
    pending = spec;
    return 1;
}

/* c's block is f from now on (f NULL: c has none); the caller holds table_lock */
static void table_put(void *c, pantocat_fast *f) {
    for (int i = 0; i < table_n; i++)
        if (table_comp[i] == c) {
            if (f) {
                table_fast[i] = f;
            } else {
                table_n--;
                table_comp[i] = table_comp[table_n];
                table_fast[i] = table_fast[table_n];
            }
            return;
        }
    if (f && table_n < TABLE_MAX) {
        table_comp[table_n] = c;
        table_fast[table_n] = f;
        table_n++;
    }
}

static pantocat_fast *find(void *c) {
    pantocat_fast *f = NULL;
    pthread_mutex_lock(&table_lock);
    for (int i = 0; i < table_n; i++)
        if (table_comp[i] == c) { f = table_fast[i]; break; }
    pthread_mutex_unlock(&table_lock);
    return f;
}

/* -1: no values block for this instance; 0: registered, inactive; 1: answering in C */
__attribute__((visibility("default"))) int pantocat_fast_state(void *c) {
    pantocat_fast *f = find(c);
    return f ? f->active : -1;
}

static int slot(const pantocat_fast *f, unsigned int vr) {
    for (int k = 0; k < f->n; k++)
        if (f->vr[k] == vr) return k;
    return -1;
}

/* A C/C++ host's thread has no Python thread state: pythonfmu (which initialises Python on a
   thread of its own) then calls PyGILState_Ensure/Release around every FMI call, and each pair
   creates and deletes a thread state. Once per host thread, after Python is up, the loader
   gives the thread a thread state of its own and keeps it (without holding the GIL between
   calls), so that pythonfmu's pair only takes and drops the GIL. A Python thread (a Python
   host) has one already: nothing is done there. */
typedef int (*py_int_t)(void);
typedef void *(*py_ptr_t)(void);
static __thread int thread_ready;
static py_int_t py_is_initialized, py_gil_ensure;
static py_ptr_t py_this_thread_state, py_save_thread;

static void python_thread(void) {
    if (!py_is_initialized) {
        py_is_initialized = (py_int_t)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        py_this_thread_state = (py_ptr_t)dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
        py_gil_ensure = (py_int_t)dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        py_save_thread = (py_ptr_t)dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    }
    if (!py_is_initialized || !py_this_thread_state || !py_gil_ensure || !py_save_thread
        || !py_is_initialized())
        return; /* not yet: try again at the next call */
    thread_ready = 1;
    if (py_this_thread_state()) return;
    py_gil_ensure();   /* a thread state for this thread, kept for good ... */
    py_save_thread();  /* ... and the GIL released: pythonfmu takes it per call */
}

/* ------------------------------------------------------------------ finding a Python */

#define TEXT_MAX 65536
typedef struct {
    char version[16], home[4096], path[TEXT_MAX], missing[256];
    char lib[4][4096]; /* libpython candidates, absolute paths or sonames */
    int n_lib;
} python_t;

static char load_error[8192]; /* why no Python could be loaded ("" once loaded) */

static int is_dir(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 && S_ISDIR(st.st_mode);
}

/* Run `python -I -c PROBE` (python searched on PATH when it has no '/') and parse its report
   into py; 0 on success, else -1 with the reason in why. */
static int probe(const char *python, python_t *py, char *why, size_t why_n) {
    int fd[2];
    if (pipe(fd) != 0) { snprintf(why, why_n, "pipe: %s", strerror(errno)); return -1; }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addclose(&fa, fd[0]);
    posix_spawn_file_actions_addclose(&fa, fd[1]);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", 01 /* O_WRONLY */, 0);
    char *argv[] = {(char *)python, "-I", "-c", (char *)PANTOCAT_PROBE, NULL};
    pid_t pid;
    int err = posix_spawnp(&pid, python, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (err) {
        close(fd[0]);
        snprintf(why, why_n, "cannot run %s: %s", python, strerror(err));
        return -1;
    }
    static char out[TEXT_MAX * 2];
    size_t len = 0;
    ssize_t r;
    while ((r = read(fd[0], out + len, sizeof out - 1 - len)) > 0 || (r < 0 && errno == EINTR))
        if (r > 0) len += (size_t)r;
    close(fd[0]);
    out[len] = 0;
    int status = 0; /* stays 0 if the host reaps children itself (SIGCHLD ignored) */
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || strncmp(out, "pantocat-probe\n", 15)) {
        snprintf(why, why_n, "%s does not run as a Python 3 (exit status %d)", python,
                 WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return -1;
    }
    memset(py, 0, sizeof *py);
    size_t path_len = 0;
    for (char *line = strtok(out + 15, "\n"); line; line = strtok(NULL, "\n")) {
        char *value = strchr(line, ' ');
        if (!value) continue;
        *value++ = 0;
        if (!strcmp(line, "version")) {
            snprintf(py->version, sizeof py->version, "%s", value);
        } else if (!strcmp(line, "home")) {
            snprintf(py->home, sizeof py->home, "%s", value);
        } else if (!strcmp(line, "path")) {
            size_t n = strlen(value);
            if (path_len + n + 2 < sizeof py->path) {
                if (path_len) py->path[path_len++] = ':';
                memcpy(py->path + path_len, value, n + 1);
                path_len += n;
            }
        } else if (!strcmp(line, "lib") && py->n_lib < 4) {
            snprintf(py->lib[py->n_lib++], sizeof py->lib[0], "%s", value);
        } else if (!strcmp(line, "missing")) {
            size_t m = strlen(py->missing);
            snprintf(py->missing + m, sizeof py->missing - m, "%s%s", m ? ", " : "", value);
        }
    }
    if (strcmp(py->version, PANTOCAT_BUILD_VERSION)) {
        snprintf(why, why_n, "%s is Python %s", python, py->version);
        return -1;
    }
    if (py->missing[0]) {
        snprintf(why, why_n, "%s lacks %s", python, py->missing);
        return -1;
    }
    if (!py->n_lib) {
        snprintf(why, why_n, "%s has no shared libpython", python);
        return -1;
    }
    return 0;
}

/* The building interpreter, if its files are still there. */
static int build_python(python_t *py, char *why, size_t why_n) {
    memset(py, 0, sizeof *py);
    snprintf(py->version, sizeof py->version, "%s", PANTOCAT_BUILD_VERSION);
    snprintf(py->home, sizeof py->home, "%s", PANTOCAT_BUILD_HOME);
    snprintf(py->path, sizeof py->path, "%s", PANTOCAT_BUILD_PATH);
    snprintf(py->lib[0], sizeof py->lib[0], "%s", PANTOCAT_BUILD_LIB);
    py->n_lib = 1;
    if (access(py->lib[0], R_OK) != 0) {
        snprintf(why, why_n, "%s is gone", py->lib[0]);
        return -1;
    }
    if (!is_dir(py->home)) {
        snprintf(why, why_n, "%s is gone", py->home);
        return -1;
    }
    char path[TEXT_MAX];
    snprintf(path, sizeof path, "%s", py->path);
    for (char *dir = strtok(path, ":"); dir; dir = strtok(NULL, ":"))
        if (!is_dir(dir)) {
            snprintf(why, why_n, "%s is gone", dir);
            return -1;
        }
    return 0;
}

/* Set PYTHONHOME / PYTHONPATH for py and load its libpython; 0 on success. */
static int use_python(const python_t *py, const char *who, char *why, size_t why_n) {
    if (!getenv("PYTHONHOME")) setenv("PYTHONHOME", py->home, 1);
    const char *old = getenv("PYTHONPATH");
    if (old && *old) {
        static char path[TEXT_MAX * 2];
        snprintf(path, sizeof path, "%s:%s", py->path, old);
        setenv("PYTHONPATH", path, 1);
    } else {
        setenv("PYTHONPATH", py->path, 1);
    }
    const char *last = "";
    for (int i = 0; i < py->n_lib; i++) {
        if (dlopen(py->lib[i], RTLD_NOW | RTLD_GLOBAL)) return 0;
        last = dlerror();
    }
    snprintf(why, why_n, "%s: cannot load its libpython: %s", who, last ? last : "");
    return -1;
}

#define NEEDS                                                                              \
    "a Python " PANTOCAT_BUILD_VERSION " with " PANTOCAT_PACKAGES " installed and a shared " \
    "libpython" PANTOCAT_BUILD_VERSION

/* Find and load a Python (see the top of the file); "" in load_error on success. */
static int find_python(void) {
    static python_t py;
    char why[2][2048];
    const char *named = getenv("PANTOCAT_FMU_PYTHON");
    if (named && *named) {
        if (probe(named, &py, why[0], sizeof why[0]) == 0
            && use_python(&py, named, why[0], sizeof why[0]) == 0)
            return 0;
        snprintf(load_error, sizeof load_error,
                 "pantocat FMU: PANTOCAT_FMU_PYTHON=%s cannot run this FMU (%s); it must name "
                 "the executable of " NEEDS " (the FMU was built with %s)",
                 named, why[0], PANTOCAT_BUILD_PYTHON);
        return -1;
    }
    if (build_python(&py, why[0], sizeof why[0]) == 0)
        return use_python(&py, PANTOCAT_BUILD_PYTHON, load_error, sizeof load_error);
    if (probe("python3", &py, why[1], sizeof why[1]) == 0)
        return use_python(&py, "python3 on PATH", load_error, sizeof load_error);
    snprintf(load_error, sizeof load_error,
             "pantocat FMU: no Python to run this FMU: it needs " NEEDS "; set "
             "PANTOCAT_FMU_PYTHON to such an interpreter (e.g. /path/to/venv/bin/python3) or "
             "put one first on PATH as python3 (the building interpreter %s: %s; python3 on "
             "PATH: %s)", PANTOCAT_BUILD_PYTHON, why[0], why[1]);
    return -1;
}

/* pythonfmu's binary at process exit. It can never be unloaded (it defines STB_GNU_UNIQUE
   symbols: glibc marks it NODELETE), so it always ends with the process, and exit() then runs
   the C++ destructor of its static std::shared_ptr<PyState> (an exit handler, registered when
   the library was loaded) before the library's __attribute__((destructor)) function (run later
   by _dl_fini), which calls finalizePythonInterpreter: `pyState = nullptr` on the destroyed
   shared_ptr decrements the use count inside its already freed block, which corrupts glibc's
   free lists whenever that block is in a bin rather than the tcache ("corrupted double-linked
   list", exit status 134, now and then; with or without this loader). The loader calls
   finalizePythonInterpreter (exported) itself from an exit handler registered after loading
   the library, so that it runs first: the PyState goes as pythonfmu means it to (in a C/C++
   host its thread finalises Python, at the same stage of exit() as before), and the
   shared_ptr is empty when its destructor and then the library's destructor function see it.
   The loader pins itself (RTLD_NODELETE) so that the handler stays valid and runs only at
   exit: it never unloads pythonfmu's binary anyway. */
static void (*real_finalize)(void);

static void finalize_at_exit(void) {
    void (*f)(void) = real_finalize;
    real_finalize = NULL;
    if (f) f();
}

static void order_exit(void *lib, const char *self) {
    void *f = dlsym(lib, "finalizePythonInterpreter");
    if (!f || !dlopen(self, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE)) return;
    real_finalize = (void (*)(void))f;
    atexit(finalize_at_exit);
}

static pthread_once_t load_once = PTHREAD_ONCE_INIT;

static void load(void) {
    Dl_info info;
    char path[4096];
    load_error[0] = 0;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized") && find_python() != 0) {
        if (!load_error[0]) snprintf(load_error, sizeof load_error, "pantocat FMU: no Python");
        return;
    }
    if (!dladdr((void *)&load, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "pantocat FMU: cannot find its own binary");
        return;
    }
    snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    snprintf(slash ? slash + 1 : path, sizeof path - (slash ? (size_t)(slash + 1 - path) : 0),
             "%s", PANTOCAT_REAL);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        snprintf(load_error, sizeof load_error, "pantocat FMU: cannot load %s: %s", path,
                 dlerror());
        return;
    }
    for (int i = 0; i < PANTOCAT_N_FUNCS; i++) {
        void *f = dlsym(lib, names[i]);
        if (f) pantocat_fwd[i] = f;
    }
    order_exit(lib, info.dli_fname);
}

/* ------------------------------------------------------------------ the FMI functions */

static __thread int failed; /* set by pantocat_fail() during the forwarded call */
__attribute__((visibility("default"))) void pantocat_fail(void) { failed = 1; }
/* return the forwarded call's status, fmi2Error (3) where the adapter called pantocat_fail */
#define PANTOCAT_STATUS(call)                                                              \
    do {                                                                                   \
        failed = 0;                                                                        \
        int status_ = (call);                                                              \
        if (failed && status_ < 3) status_ = 3;                                            \
        failed = 0;                                                                        \
        return status_;                                                                    \
    } while (0)

typedef void (*logger_t)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    logger_t logger;
    void *allocate, *free_, *step_finished;
    void *environment;
} callbacks_t;

typedef void *(*inst_t)(const char *, int, const char *, const char *, const void *, int, int);
typedef void (*free_t)(void *);
typedef int (*reset_t)(void *);
typedef int (*step_t)(void *, double, double, int);
typedef int (*get_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_t)(void *, const unsigned int *, size_t, const double *);

/* Answered here, so that they work before pythonfmu's binary is loaded. */
__attribute__((visibility("default"))) const char *fmi2GetTypesPlatform(void) {
    return "default";
}

__attribute__((visibility("default"))) const char *fmi2GetVersion(void) { return "2.0"; }

__attribute__((visibility("default"))) void *fmi2Instantiate(const char *name, int type,
        const char *guid, const char *resources, const void *callbacks, int visible,
        int logging) {
    pthread_once(&load_once, load);
    if (load_error[0]) {
        const callbacks_t *cb = callbacks;
        if (cb && cb->logger)
            cb->logger(cb->environment, name ? name : "", 3 /* fmi2Error */,
                       "logStatusError", "%s", load_error);
        else
            fprintf(stderr, "%s\n", load_error);
        return NULL;
    }
    pending = NULL;
    void *c = ((inst_t)pantocat_fwd[I_fmi2Instantiate])(name, type, guid, resources, callbacks,
                                                         visible, logging);
    if (!c && !logging) {
        /* pythonfmu tells why an instance could not be made (a Python exception: a package
           missing in the host's Python, ...) only to a host that asked for debug logging:
           ask once more with it on, so that the reason reaches the host's logger (the same
           failure again: a failed import leaves nothing behind) */
        c = ((inst_t)pantocat_fwd[I_fmi2Instantiate])(name, type, guid, resources, callbacks,
                                                     visible, 1);
        if (c)
            ((int (*)(void *, int, size_t, const char *const *))
                 pantocat_fwd[I_fmi2SetDebugLogging])(c, 0, 0, NULL);
    }
    if (!thread_ready) python_thread();
    if (c && pending) {
        pthread_mutex_lock(&table_lock);
        table_put(c, pending);
        pthread_mutex_unlock(&table_lock);
    }
    pending = NULL;
    return c;
}

/* fmi2Reset makes pythonfmu create a new adapter object, which registers a new block: the
   old one is freed with the old object */
__attribute__((visibility("default"))) int fmi2Reset(void *c) {
    pending = NULL;
    int status = ((reset_t)pantocat_fwd[I_fmi2Reset])(c);
    pthread_mutex_lock(&table_lock);
    table_put(c, pending); /* the new block, or none: forget the old one */
    pthread_mutex_unlock(&table_lock);
    pending = NULL;
    return status;
}

__attribute__((visibility("default"))) void fmi2FreeInstance(void *c) {
    pthread_mutex_lock(&table_lock);
    table_put(c, NULL);
    pthread_mutex_unlock(&table_lock);
    ((free_t)pantocat_fwd[I_fmi2FreeInstance])(c);
}

/* fmi2Error where the adapter called pantocat_fail (the catenary's state blew up), else
   pythonfmu's status (fmi2Discard for a refused step) */
__attribute__((visibility("default"))) int fmi2DoStep(void *c, double t, double h,
                                                      int no_set_prior) {
    if (!thread_ready) python_thread();
    PANTOCAT_STATUS(((step_t)pantocat_fwd[I_fmi2DoStep])(c, t, h, no_set_prior));
}

__attribute__((visibility("default"))) int fmi2GetReal(void *c, const unsigned int *vr,
                                                       size_t nvr, double *value) {
    pantocat_fast *f = find(c);
    if (f && f->active) {
        size_t i;
        for (i = 0; i < nvr; i++) {
            int k = slot(f, vr[i]);
            if (k < 0) break;
            if (f->kind[k] == 2) {
                double w = *f->spring_head, pen = w - *f->spring_wire;
                value[i] = (isfinite(w) && pen > 0.0) ? f->spring_gain * pen : 0.0;
            } else {
                value[i] = *f->ptr[k];
            }
        }
        if (i == nvr) return 0;
    }
    if (!thread_ready) python_thread();
    PANTOCAT_STATUS(((get_t)pantocat_fwd[I_fmi2GetReal])(c, vr, nvr, value));
}

__attribute__((visibility("default"))) int fmi2SetReal(void *c, const unsigned int *vr,
                                                       size_t nvr, const double *value) {
    pantocat_fast *f = find(c);
    if (f && f->active) {
        size_t i;
        for (i = 0; i < nvr; i++) {
            int k = slot(f, vr[i]);
            if (k < 0 || f->kind[k] != 0) break;
        }
        if (i == nvr) {
            for (i = 0; i < nvr; i++) *f->ptr[slot(f, vr[i])] = value[i];
            return 0;
        }
    }
    if (!thread_ready) python_thread();
    PANTOCAT_STATUS(((set_t)pantocat_fwd[I_fmi2SetReal])(c, vr, nvr, value));
}

/* fmi2Error, not fmi2Fatal. pythonfmu turns every Python exception into fmi2Fatal (which
   says that all instances are corrupted; it also leaves the instance with pointers to freed
   objects) and has no way to fail a call otherwise. An adapter that refuses a call (bad
   parameters at exitInitializationMode, a fixed parameter set after it, an unknown value
   reference, bytes that are no saved state, a doStep whose catenary state blew up, any
   exception of the methods that fmus/adapter/status.py guards) logs the reason, calls
   pantocat_fail() and returns normally; these functions (and fmi2DoStep and fmi2GetReal
   above) then answer fmi2Error. The flag is per thread: pythonfmu runs the adapter on the
   calling thread. */
#define CHECKED(name, params, args)                                                        \
    __attribute__((visibility("default"))) int name params {                               \
        if (!thread_ready) python_thread();                                                \
        PANTOCAT_STATUS(((int(*) params)pantocat_fwd[I_##name]) args);                     \
    }

CHECKED(fmi2SetupExperiment, (void *c, int tol_defined, double tol, double t0,
        int stop_defined, double stop), (c, tol_defined, tol, t0, stop_defined, stop))
CHECKED(fmi2EnterInitializationMode, (void *c), (c))
CHECKED(fmi2ExitInitializationMode, (void *c), (c))
CHECKED(fmi2Terminate, (void *c), (c))
CHECKED(fmi2GetInteger, (void *c, const unsigned int *vr, size_t nvr, int *value),
        (c, vr, nvr, value))
CHECKED(fmi2GetBoolean, (void *c, const unsigned int *vr, size_t nvr, int *value),
        (c, vr, nvr, value))
CHECKED(fmi2GetString, (void *c, const unsigned int *vr, size_t nvr, const char **value),
        (c, vr, nvr, value))
CHECKED(fmi2SetInteger, (void *c, const unsigned int *vr, size_t nvr, const int *value),
        (c, vr, nvr, value))
CHECKED(fmi2SetBoolean, (void *c, const unsigned int *vr, size_t nvr, const int *value),
        (c, vr, nvr, value))
CHECKED(fmi2SetString, (void *c, const unsigned int *vr, size_t nvr, const char *const *value),
        (c, vr, nvr, value))
CHECKED(fmi2GetFMUstate, (void *c, void **state), (c, state))
CHECKED(fmi2SetFMUstate, (void *c, void *state), (c, state))
CHECKED(fmi2DeSerializeFMUstate, (void *c, const char *bytes, size_t size, void **state),
        (c, bytes, size, state))
