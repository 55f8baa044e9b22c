"""The FMUs in a non-Python FMI host: a minimal C host of our own (tests/c_host/fmi2_host.c:
dlopen, the fmi2 calls, the master's jacobi loop), built here with the system C compiler.

The FMUs' binaries are the build's C loader (fmus/c_loader.py): the host runs with no Python
variables in its environment and a bare PATH, and its values must equal the fmpy master's.
pythonfmu's own binary (``<Id>.pythonfmu.so``) fails there with ``_Py_NoneStruct``; with
LD_PRELOAD of libpython, PYTHONHOME and PYTHONPATH (what a C host needs without the loader) it
runs too."""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
N, H = 60, 7e-4

REFERENCE = """
import json, os, sys
from pathlib import Path
from master.cosim import CoSimSetup, run_fmus
rows = []
setup = CoSimSetup(catenary_fmu=Path(sys.argv[1]), pantograph_fmu=Path(sys.argv[2]),
                   catenary_values={}, pantograph_values={}, t_end=float(sys.argv[3]),
                   step=float(sys.argv[4]))
run_fmus(setup, lambda row: rows.append(row[:3]))
print(json.dumps(rows))
sys.stdout.flush()
os._exit(0)
"""


def _libpython():
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    return path if path.exists() else None


@pytest.mark.fmu
@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
@pytest.mark.skipif(_libpython() is None, reason="this Python has no shared libpython")
def test_c_host_runs_the_fmus_like_the_master(tmp_path):
    from fmpy import read_model_description

    from master.registry import ensure_fmus

    host = tmp_path / "fmi2_host"
    done = subprocess.run(["gcc", "-O1", "-Wall", "-o", str(host),
                           str(REPO / "tests" / "c_host" / "fmi2_host.c"), "-ldl"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    paths = ensure_fmus(["catenary.fmu", "pantograph_2mass.fmu"])
    args = []
    for role, name, vars_ in (("catenary", "catenary.fmu",
                               ["head_displacement", "contact_force",
                                "contact_wire_displacement"]),
                              ("pantograph", "pantograph_2mass.fmu",
                               ["contact_force", "head_displacement",
                                "initial_head_displacement"])):
        md = read_model_description(str(paths[name]))
        unzip = tmp_path / role
        with zipfile.ZipFile(paths[name]) as z:
            z.extractall(unzip)
        mid = md.coSimulation.modelIdentifier
        vr = {v.name: v.valueReference for v in md.modelVariables}
        args += [str(unzip / "binaries" / "linux64" / f"{mid}.so"),
                 (unzip / "resources").as_uri(), md.guid, mid, *(str(vr[v]) for v in vars_)]
    args += [str(N), repr(H)]
    raw = [a.replace(".so", ".pythonfmu.so") if a.endswith(".so") else a for a in args]
    assert Path(raw[0]).exists() and Path(raw[7]).exists(), "the build put in no C loader"

    bare = {k: v for k, v in os.environ.items()
            if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "VIRTUAL_ENV")
            and not k.startswith("PANTOCAT")}
    bare["PATH"] = "/usr/bin:/bin"

    def host_rows(argv, env):
        done = subprocess.run([str(host), *argv], capture_output=True, text=True, env=env,
                              timeout=300, cwd=tmp_path)
        assert done.returncode == 0, done.stderr[-3000:]
        return np.array([[float(x) for x in line.split()] for line in done.stdout.splitlines()])

    # pythonfmu's binary without the environment: the known failure in C hosts
    done = subprocess.run([str(host), *raw], capture_output=True, text=True, env=bare,
                          timeout=120, cwd=tmp_path)
    assert done.returncode != 0 and "_Py_NoneStruct" in done.stderr, done.stderr[-2000:]
    # ... with it
    env = dict(bare, LD_PRELOAD=str(_libpython()), PYTHONHOME=sys.base_prefix,
               PYTHONPATH=sysconfig.get_paths()["purelib"])
    raw_rows = host_rows(raw, env)
    # the FMUs as built (the loader): nothing set
    c_rows = host_rows(args, bare)

    ref = subprocess.run([sys.executable, "-c", REFERENCE, str(paths["catenary.fmu"]),
                          str(paths["pantograph_2mass.fmu"]), str(N * H), repr(H)],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert ref.returncode == 0, ref.stderr[-3000:]
    m_rows = np.array(json.loads(ref.stdout))
    assert c_rows.shape == raw_rows.shape == m_rows.shape == (N + 1, 3)
    assert np.max(np.abs(c_rows[:, 1])) > 1.0  # a real contact force, not zeros
    np.testing.assert_allclose(c_rows, m_rows, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(raw_rows, m_rows, rtol=1e-12, atol=1e-12)
