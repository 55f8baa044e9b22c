"""A loader in the FMU's binary, so that C/C++ FMI hosts load pythonfmu FMUs with no
environment set by the user (``python -m fmus.build`` applies it to every FMU it builds).

pythonfmu 0.7.0's ``binaries/linux64/<Id>.so`` does not link libpython: outside a Python
process it fails with ``undefined symbol: _Py_NoneStruct``, and the interpreter it starts cannot
find its standard library or numpy. The build moves that library to ``<Id>.pythonfmu.so`` and
puts in its place a small C library, ``loader.c`` beside this file (compiled here with the
system C compiler), that

- when instantiated in a process without a Python runtime (no ``Py_IsInitialized`` symbol in
  the global scope) finds a Python, in this order:

  1. the interpreter named by the environment variable :data:`PYTHON_VARIABLE`
     (``PANTOCAT_FMU_PYTHON=/path/to/python3``); when set, no other is tried;
  2. the interpreter the FMU was built with, if its prefix, site-packages and libpython
     still exist;
  3. ``python3`` on ``PATH``, if it has the build's Python version (major.minor), the
     packages of :data:`NEEDED` and a shared libpython.

  (1) and (3) run the interpreter once (``python3 -I -c`` :data:`PROBE`) to learn its prefix,
  site-packages and libpython. The loader then sets ``PYTHONHOME`` (unless set) to that
  prefix, puts the site-packages in front of ``PYTHONPATH``, loads the libpython with
  ``RTLD_GLOBAL`` (numpy's extension modules need its symbols too) and then
  ``<Id>.pythonfmu.so``. When no Python is found, ``fmi2Instantiate`` logs one line through
  the host's logger (fmi2Error, category ``logStatusError``) naming the variable, the
  packages and the Python version, and returns NULL;
- forwards every other ``fmi2*`` function to ``<Id>.pythonfmu.so`` (an indirect jump each,
  x86-64; ``fmi2GetTypesPlatform`` and ``fmi2GetVersion`` it answers itself),
- except that ``fmi2GetReal`` / ``fmi2SetReal`` answer in C for the exchange variables an
  adapter registered with ``pantocat_register`` during ``fmi2Instantiate`` (the values block
  of :mod:`fmus.adapter.values`; ``fmi2Reset`` takes the new adapter object's block,
  ``fmi2FreeInstance`` forgets it). Everything else, and every call while the block is
  inactive, is forwarded;
- and that the functions that enter the adapter's Python (``fmi2SetupExperiment``, the
  initialisation modes, ``fmi2DoStep``, ``fmi2Terminate``,
  ``fmi2{Get,Set}{Real,Integer,Boolean,String}``, ``fmi2{Get,Set}FMUstate``,
  ``fmi2DeSerializeFMUstate``) answer fmi2Error where the adapter refused the call with
  ``pantocat_fail`` (:mod:`fmus.adapter.status`; pythonfmu itself can only fail a call with
  fmi2Fatal).
- at process exit, calls pythonfmu's ``finalizePythonInterpreter`` before pythonfmu's own exit
  handlers do (pythonfmu 0.7.0's binary otherwise writes into a block it has freed at every
  exit, which aborted processes now and then; see ``order_exit`` in loader.c).

In a Python host (fmpy, libcosimpy, ecospy) the runtime is there and nothing but the
forwarding, the error statuses and the exit order happen. Without ``gcc``, on another platform,
or with a Python that has no shared libpython, the binary is left as pythonfmu built it and
:func:`add_loader` says why (docs/fmi.md says what a C host then needs).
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

#: The environment variable naming the Python interpreter an FMU runs in, in a C/C++ host.
PYTHON_VARIABLE = "PANTOCAT_FMU_PYTHON"
#: The packages that interpreter must have (numba is optional: without it the catenary
#: runs its numpy path; pythonfmu's Python side travels inside the FMU).
NEEDED = ("numpy", "scipy")
#: The C source of the loader (package data).
SOURCE = Path(__file__).resolve().parent / "loader.c"
#: Reports an interpreter to the loader, one ``key value`` per line after a header line: its
#: version, prefix (``sys.base_prefix``), site-packages, libpython candidates (absolute
#: paths, or sonames for dlopen to search) and the packages of NEEDED it lacks.
PROBE = """\
import importlib.util, os, site, sys, sysconfig
print("pantocat-probe")
print("version %d.%d" % sys.version_info[:2])
print("home", sys.base_prefix)
for p in site.getsitepackages():
    if os.path.isdir(p) and ":" not in p and "\\n" not in p:
        print("path", p)
for name in NEEDED:
    if importlib.util.find_spec(name) is None:
        print("missing", name)
v = sysconfig.get_config_var
libs = []
for name in (v("INSTSONAME"), v("LDLIBRARY"), "libpython%d.%d.so.1.0" % sys.version_info[:2]):
    if name and ".so" in name:
        full = os.path.join(v("LIBDIR") or "", name)
        lib = full if os.path.exists(full) else name
        if lib not in libs:
            libs.append(lib)
            print("lib", lib)
""".replace("NEEDED", repr(NEEDED))


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def libpython() -> Path | None:
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and (libdir / name).exists():
            return libdir / name
    return None


def probe(python: str) -> dict[str, list[str]]:
    """What the loader learns about the interpreter ``python``: key -> values of PROBE's
    report (``version``, ``home``, ``path``, ``lib``, ``missing``)."""
    done = subprocess.run([python, "-I", "-c", PROBE], capture_output=True, text=True, check=True)
    lines = done.stdout.splitlines()
    assert lines and lines[0] == "pantocat-probe", done.stdout
    report: dict[str, list[str]] = {}
    for line in lines[1:]:
        key, _, value = line.partition(" ")
        report.setdefault(key, []).append(value)
    return report


def _exported_fmi2(so: bytes) -> list[str]:
    with tempfile.NamedTemporaryFile(suffix=".so") as tmp:
        tmp.write(so)
        tmp.flush()
        done = subprocess.run(
            ["nm", "-D", "--defined-only", tmp.name], capture_output=True, text=True, check=True
        )
    return sorted(
        {
            line.split()[-1]
            for line in done.stdout.splitlines()
            if line.split() and line.split()[-1].startswith("fmi2")
        }
    )


#: The functions the loader implements itself (the rest it forwards).
OWN = (
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2Reset",
    "fmi2DoStep",
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    # fmi2Error where the adapter calls pantocat_fail (fmus/adapter/status.py: ENTRIES)
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2DeSerializeFMUstate",
)


def build_header(names: list[str], real_name: str, lib: Path) -> str:
    """``pantocat_build.h`` for loader.c: the functions of pythonfmu's binary and what the
    loader knows of the building interpreter (see the top of loader.c)."""
    report = probe(sys.executable)
    version = report["version"][0]
    table = " ".join(f"X({n}, {i})" for i, n in enumerate(names))
    forwarded = " ".join(f"X({n}, {i})" for i, n in enumerate(names) if n not in OWN)
    packages = " and ".join(NEEDED) if len(NEEDED) < 3 else ", ".join(NEEDED)
    defines = {
        "PANTOCAT_N_FUNCS": str(len(names)),
        "PANTOCAT_FUNCS(X)": table,
        "PANTOCAT_FORWARDED(X)": forwarded,
        "PANTOCAT_REAL": _c_string(real_name),
        "PANTOCAT_BUILD_VERSION": _c_string(version),
        "PANTOCAT_BUILD_PYTHON": _c_string(sys.executable),
        "PANTOCAT_BUILD_HOME": _c_string(sys.base_prefix),
        "PANTOCAT_BUILD_PATH": _c_string(":".join(report.get("path", []))),
        "PANTOCAT_BUILD_LIB": _c_string(str(lib)),
        "PANTOCAT_PACKAGES": _c_string(packages),
        "PANTOCAT_PROBE": _c_string(PROBE),
    }
    return "".join(f"#define {k} {v}\n" for k, v in defines.items())


def add_loader(fmu: Path) -> str | None:
    """Put the loader into ``fmu`` (in place). None when done, else why it was not."""
    if sys.platform != "linux" or platform.machine() != "x86_64":
        return f"no C loader for {sys.platform}/{platform.machine()} (linux x86_64 only)"
    for tool in ("gcc", "nm"):
        if shutil.which(tool) is None:
            return f"no C loader: {tool} not found"
    if not SOURCE.is_file():
        return f"no C loader: {SOURCE} is missing"
    lib = libpython()
    if lib is None:
        return (
            f"no C loader: this Python ({sys.executable}) has no shared libpython; C/C++ "
            "hosts need a libpython preloaded (see docs/fmi.md)"
        )
    with zipfile.ZipFile(fmu) as z:
        members = [
            n
            for n in z.namelist()
            if n.startswith("binaries/linux64/")
            and n.endswith(".so")
            and not n.endswith(".pythonfmu.so")
        ]
        if len(members) != 1:
            return f"no C loader: {len(members)} linux64 binaries in {fmu.name}"
        member = members[0]
        real = z.read(member)
    names = _exported_fmi2(real)
    missing = [n for n in OWN if n not in names]
    if missing:
        return f"no C loader: the binary lacks {', '.join(missing)}"
    real_name = Path(member).stem + ".pythonfmu.so"
    with tempfile.TemporaryDirectory(prefix="fmu_loader_") as tmp:
        (Path(tmp) / "pantocat_build.h").write_text(build_header(names, real_name, lib))
        out = Path(tmp) / "loader.so"
        done = subprocess.run(
            [
                "gcc",
                "-O2",
                "-shared",
                "-fPIC",
                "-pthread",
                "-I",
                tmp,
                "-o",
                str(out),
                str(SOURCE),
                "-ldl",
            ],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            return f"no C loader: gcc failed: {done.stderr.strip()[-500:]}"
        shim = out.read_bytes()
    tmp_fmu = fmu.with_suffix(".loader.tmp")
    with zipfile.ZipFile(fmu) as src_z, zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src_z.infolist():
            dst.writestr(info, shim if info.filename == member else src_z.read(info))
        dst.writestr(str(Path(member).parent / real_name), real)
    tmp_fmu.replace(fmu)
    return None
