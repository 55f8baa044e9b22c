"""The master's co-simulation loop compiled (``_loop.c`` beside this file), used by
:func:`master.cosim.engine.run_fmus` where a C compiler is available.

From Python, each FMI call costs a ctypes call (six per step) before the FMU does anything;
the loop in C makes the same calls, in the same order, with
the same arithmetic, for a block of communication points per Python call, so the rows are
equal bit for bit (``tests/test_master.py``). The FMUs are loaded, instantiated and initialised
by fmpy as before; only the stepping loop moves.

The library is compiled once with ``gcc -O2`` into the per-user cache folder
(:func:`master.paths.native_dirs`), named by a hash of the source, and loaded with ctypes'
``PyDLL`` (the GIL stays held: pythonfmu's FMUs run in this interpreter and take it again at
once, which nests). Without gcc :func:`library` returns None and the Python loop runs (as it
does with ``CoSimSetup(loop="python")``).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

from master.paths import native_dirs

SOURCE = Path(__file__).with_name("_loop.c")
#: fail_call codes of _loop.c -> (which unit, which FMI function)
CALLS = {
    1: ("pantograph", "fmi2GetReal"),
    2: ("catenary", "fmi2SetReal"),
    3: ("catenary", "fmi2GetReal"),
    4: ("pantograph", "fmi2SetReal"),
    5: ("pantograph", "fmi2DoStep"),
    6: ("catenary", "fmi2DoStep"),
}
_P = ctypes.c_void_p
_PD = ctypes.POINTER(ctypes.c_double)
_PU = ctypes.POINTER(ctypes.c_uint)


class Loop(ctypes.Structure):
    """``pantocat_loop`` of _loop.c (same fields, same order)."""

    _fields_ = [
        ("cc", _P),
        ("pc", _P),
        ("c_get", _P),
        ("c_set", _P),
        ("c_do", _P),
        ("p_get", _P),
        ("p_set", _P),
        ("p_do", _P),
        ("c_out_vr", _PU),
        ("c_in_vr", _PU),
        ("p_out_vr", _PU),
        ("p_in_vr", _PU),
        ("n_rec", ctypes.c_long),
        ("n_pout", ctypes.c_long),
        ("h", ctypes.c_double),
        ("n_steps", ctypes.c_long),
        ("every", ctypes.c_long),
        ("gauss_seidel", ctypes.c_int),
        ("with_velocity", ctypes.c_int),
        ("k", ctypes.c_long),
        ("c_out", _PD),
        ("p_out", _PD),
        ("fail_call", ctypes.c_int),
        ("fail_status", ctypes.c_int),
        ("fail_t", ctypes.c_double),
    ]


_LIB: list = []  # [library or None], once per process


def library():
    """The compiled loop's ``pantocat_loop_run`` (a ctypes function), or None."""
    if _LIB:
        return _LIB[0]
    fn = None
    source = SOURCE.read_bytes()
    name = f"libpantocat_loop-{hashlib.sha1(source).hexdigest()[:12]}.so"
    gcc = shutil.which("gcc")
    for folder in native_dirs():
        path = folder / name
        if not path.exists() and gcc:
            try:
                folder.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                done = subprocess.run(
                    [gcc, "-O2", "-shared", "-fPIC", "-o", str(tmp), str(SOURCE), "-lm"],
                    capture_output=True,
                    text=True,
                )
                if done.returncode != 0:
                    break  # the compiler refuses the source: it will elsewhere too
                tmp.replace(path)
            except OSError:
                continue  # not writable here: the next folder
        if path.exists():
            try:
                lib = ctypes.PyDLL(str(path))
            except OSError:
                continue
            fn = lib.pantocat_loop_run
            fn.argtypes = [ctypes.POINTER(Loop), _PD, ctypes.c_long, ctypes.c_long]
            fn.restype = ctypes.c_long
            break
    _LIB.append(fn)
    return fn
