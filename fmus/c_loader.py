"""A loader in the FMU's binary, so that C/C++ FMI hosts load pythonfmu FMUs with no
environment set by the user (``python -m fmus.build`` applies it to every FMU it builds).

pythonfmu 0.7.0's ``binaries/linux64/<Id>.so`` does not link libpython: outside a Python
process it fails with ``undefined symbol: _Py_NoneStruct``, and the interpreter it starts cannot
find its standard library or numpy. The build moves that library to ``<Id>.pythonfmu.so`` and
puts in its place a small C library (compiled here with the system C compiler) that

- when loaded into a process without a Python runtime (no ``Py_IsInitialized`` symbol in the
  global scope): sets ``PYTHONHOME`` (unless set) to the build's interpreter prefix, puts the
  build's site-packages in front of ``PYTHONPATH``, and loads the build's shared libpython
  with ``RTLD_GLOBAL`` (numpy's extension modules need its symbols too);
- then loads ``<Id>.pythonfmu.so`` beside it and forwards every ``fmi2*`` function to it (an
  indirect jump each, x86-64),
- except that ``fmi2GetReal`` / ``fmi2SetReal`` answer in C for the exchange variables an
  adapter registered with ``pantocat_register`` during ``fmi2Instantiate`` (the values block
  of :mod:`fmus.fastio`; ``fmi2Reset`` takes the new adapter object's block, ``fmi2FreeInstance``
  forgets it). Everything else, and every call
  while the block is inactive, is forwarded.

In a Python host (fmpy, libcosimpy, ecospy) the runtime is there and nothing but the
forwarding happens. The paths are recorded at build time: the FMU then works on machines
that have that interpreter at the same place. Without ``gcc``, on another platform, or with a
Python that has no shared libpython, the binary is left as pythonfmu built it and
:func:`add_loader` says why (the README says what a C host then needs).
"""

from __future__ import annotations

import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

TEMPLATE = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <math.h>
#include <pthread.h>

#define N_FUNCS %(n)d
static const char *names[N_FUNCS] = {%(names)s};
__attribute__((visibility("hidden"))) void *pantocat_fwd[N_FUNCS];

%(forwarders)s

/* The exchange values an adapter shares (fmus/fastio: class Spec has this layout). */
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

typedef void *(*inst_t)(const char *, int, const char *, const char *, const void *, int, int);
typedef void (*free_t)(void *);
typedef int (*reset_t)(void *);
typedef int (*step_t)(void *, double, double, int);
typedef int (*get_t)(void *, const unsigned int *, size_t, double *);
typedef int (*set_t)(void *, const unsigned int *, size_t, const double *);

__attribute__((visibility("default"))) void *fmi2Instantiate(const char *name, int type,
        const char *guid, const char *resources, const void *callbacks, int visible,
        int logging) {
    pending = NULL;
    void *c = ((inst_t)pantocat_fwd[%(i_inst)d])(name, type, guid, resources, callbacks,
                                                 visible, logging);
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
    int status = ((reset_t)pantocat_fwd[%(i_reset)d])(c);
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
    ((free_t)pantocat_fwd[%(i_free)d])(c);
}

__attribute__((visibility("default"))) int fmi2DoStep(void *c, double t, double h,
                                                      int no_set_prior) {
    if (!thread_ready) python_thread();
    return ((step_t)pantocat_fwd[%(i_step)d])(c, t, h, no_set_prior);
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
    return ((get_t)pantocat_fwd[%(i_get)d])(c, vr, nvr, value);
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
    return ((set_t)pantocat_fwd[%(i_set)d])(c, vr, nvr, value);
}

__attribute__((constructor)) static void pantocat_load(void) {
    Dl_info info;
    char path[4096];
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        if (!getenv("PYTHONHOME")) setenv("PYTHONHOME", %(home)s, 1);
        const char *old = getenv("PYTHONPATH");
        if (old && *old) {
            snprintf(path, sizeof path, "%%s:%%s", %(pythonpath)s, old);
            setenv("PYTHONPATH", path, 1);
        } else {
            setenv("PYTHONPATH", %(pythonpath)s, 1);
        }
        if (!dlopen(%(libpython)s, RTLD_NOW | RTLD_GLOBAL))
            fprintf(stderr, "pantocat FMU loader: cannot load %%s: %%s\n", %(libpython)s,
                    dlerror());
    }
    if (!dladdr((void *)&pantocat_load, &info) || !info.dli_fname) return;
    snprintf(path, sizeof path, "%%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    snprintf(slash ? slash + 1 : path, sizeof path - (slash ? (size_t)(slash + 1 - path) : 0),
             "%%s", %(real)s);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "pantocat FMU loader: cannot load %%s: %%s\n", path, dlerror());
        return;
    }
    for (int i = 0; i < N_FUNCS; i++) pantocat_fwd[i] = dlsym(lib, names[i]);
}
"""


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def libpython() -> Path | None:
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and (libdir / name).exists():
            return libdir / name
    return None


def _exported_fmi2(so: bytes) -> list[str]:
    with tempfile.NamedTemporaryFile(suffix=".so") as tmp:
        tmp.write(so)
        tmp.flush()
        done = subprocess.run(["nm", "-D", "--defined-only", tmp.name], capture_output=True,
                              text=True, check=True)
    return sorted({line.split()[-1] for line in done.stdout.splitlines()
                   if line.split() and line.split()[-1].startswith("fmi2")})


def add_loader(fmu: Path) -> str | None:
    """Put the loader into ``fmu`` (in place). None when done, else why it was not."""
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return f"no C loader for {sys.platform}/{platform.machine()} (linux x86_64 only)"
    for tool in ("gcc", "nm"):
        if shutil.which(tool) is None:
            return f"no C loader: {tool} not found"
    lib = libpython()
    if lib is None:
        return (f"no C loader: this Python ({sys.executable}) has no shared libpython; C/C++ "
                "hosts need a libpython preloaded (see README)")
    with zipfile.ZipFile(fmu) as z:
        members = [n for n in z.namelist() if n.startswith("binaries/linux64/")
                   and n.endswith(".so") and not n.endswith(".pythonfmu.so")]
        if len(members) != 1:
            return f"no C loader: {len(members)} linux64 binaries in {fmu.name}"
        member = members[0]
        real = z.read(member)
    names = _exported_fmi2(real)
    own = ("fmi2Instantiate", "fmi2FreeInstance", "fmi2GetReal", "fmi2SetReal", "fmi2Reset",
           "fmi2DoStep")
    missing = [n for n in own if n not in names]
    if missing:
        return f"no C loader: the binary lacks {', '.join(missing)}"
    real_name = Path(member).stem + ".pythonfmu.so"
    paths = sysconfig.get_paths()
    pythonpath = ":".join(dict.fromkeys([paths["purelib"], paths["platlib"]]))
    forwarders = "\n".join(
        f'__asm__(".globl {n}\\n.type {n},@function\\n{n}:\\n'
        f'\\tjmp *pantocat_fwd+{8 * i}(%rip)\\n");' for i, n in enumerate(names)
        if n not in own)
    source = TEMPLATE % {"n": len(names), "names": ", ".join(_c_string(n) for n in names),
                         "forwarders": forwarders, "home": _c_string(sys.base_prefix),
                         "pythonpath": _c_string(pythonpath), "libpython": _c_string(str(lib)),
                         "real": _c_string(real_name),
                         **{f"i_{k}": names.index(n) for k, n in
                            zip(("inst", "free", "get", "set", "reset", "step"), own,
                                strict=True)}}
    with tempfile.TemporaryDirectory(prefix="fmu_loader_") as tmp:
        src, out = Path(tmp) / "loader.c", Path(tmp) / "loader.so"
        src.write_text(source)
        done = subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-pthread", "-o", str(out),
                               str(src), "-ldl"], capture_output=True, text=True)
        if done.returncode != 0:
            return f"no C loader: gcc failed: {done.stderr.strip()[-500:]}"
        shim = out.read_bytes()
    tmp_fmu = fmu.with_suffix(".loader.tmp")
    with zipfile.ZipFile(fmu) as src_z, zipfile.ZipFile(tmp_fmu, "w",
                                                         zipfile.ZIP_DEFLATED) as dst:
        for info in src_z.infolist():
            dst.writestr(info, shim if info.filename == member else src_z.read(info))
        dst.writestr(str(Path(member).parent / real_name), real)
    tmp_fmu.replace(fmu)
    return None
