"""Raw FMI calls with bad arguments, and two first builds at once (issue 29, classes 2 and 11).

A host's mistake (an unknown value reference, one of another type, a parameter value that
makes the line file unreadable) answers fmi2Error with the reason logged, never fmi2Fatal,
and the instance steps on afterwards; a process that made such calls on two instances exits
cleanly. Two processes that need the FMUs of an empty folder at once both get them: one
builds, the other waits for it and uses its FMU, and the archive is whole."""

import os
import subprocess
import sys
import textwrap
import zipfile

import pytest

from tests.test_fmu_status import ERROR, OK, Instance

UNKNOWN_VR = 99999
#: the catenary's default dt (automatic, at the default grid): one core step
CATENARY_STEP = 3.5e-4


def bad_calls(fmu: Instance) -> list[tuple[str, int, list[str]]]:
    """(call, status, log lines) of every getter and setter with an unknown value reference
    and of getters of another type, on an initialised instance."""
    f = fmu.fmu
    speed = fmu.var["speed_kmh"].valueReference
    line = fmu.var["line_file"].valueReference
    calls = {
        "getReal": (f.getReal, [UNKNOWN_VR]),
        "getInteger": (f.getInteger, [UNKNOWN_VR]),
        "getBoolean": (f.getBoolean, [UNKNOWN_VR]),
        "getString": (f.getString, [UNKNOWN_VR]),
        "setReal": (f.setReal, [UNKNOWN_VR], [1.0]),
        "setInteger": (f.setInteger, [UNKNOWN_VR], [1]),
        "setBoolean": (f.setBoolean, [UNKNOWN_VR], [True]),
        "setString": (f.setString, [UNKNOWN_VR], ["x"]),
        "getInteger of a Real": (f.getInteger, [speed]),
        "getReal of a String": (f.getReal, [line]),
    }
    return [(name, *fmu.call(fn, *args)) for name, (fn, *args) in calls.items()]


@pytest.mark.fmu
def test_bad_references_and_parameters_are_errors_and_the_instance_steps_on(all_fmus, tmp_path):
    """Each call below was fmi2Fatal (pythonfmu's answer to any Python exception); now it is
    fmi2Error with one logged line naming the FMI function and the reason, and the same
    instance initialises (after the bad parameter is set right) and steps."""
    fmu = Instance(all_fmus / "catenary.fmu")
    not_a_table = tmp_path / "cat5.toml"
    not_a_table.write_text("catenary = 5\n")
    for bad in (str(not_a_table), "x" * 5000):
        assert fmu.set("line_file", bad) == (OK, [])
        status, lines = fmu.exit()
        assert status == ERROR and len(lines) == 1, (bad[:20], lines)
        assert lines[0].startswith("fmi2ExitInitializationMode: "), lines
    assert fmu.set("line_file", "") == (OK, [])
    assert fmu.exit() == (OK, [])
    answers = {name: (status, lines) for name, status, lines in bad_calls(fmu)}
    for name, (status, lines) in answers.items():
        call = name.split()[0]
        assert status == ERROR and len(lines) == 1, (name, status, lines)
        assert lines[0].startswith(f"fmi2{call[0].upper()}{call[1:]}: "), lines
    assert (
        f"value reference {UNKNOWN_VR} is no variable of the catenary FMU"
        in (answers["getReal"][1][0])
    )
    assert (
        "is the String variable 'line_file', not a Real; use fmi2GetString"
        in (answers["getReal of a String"][1][0])
    )
    assert fmu.call(fmu.fmu.doStep, 0.0, CATENARY_STEP) == (OK, [])
    assert fmu.call(fmu.fmu.doStep, CATENARY_STEP, CATENARY_STEP) == (OK, [])
    fmu.call(fmu.fmu.terminate)
    fmu.close()


@pytest.mark.fmu
def test_two_instances_exit_cleanly_after_bad_calls(all_fmus):
    """Two instances of each FMU in one process, every bad call of ``bad_calls`` on each,
    then fmi2FreeInstance and the end of the process: exit status 0, no signal (it was
    SIGSEGV: pythonfmu kept using the objects it had released at the fmi2Fatal)."""
    program = textwrap.dedent(
        f"""
        from tests.test_fmu_status import Instance
        from tests.test_fmi_robustness import bad_calls
        folder = {str(all_fmus)!r}
        fmus = [Instance(f"{{folder}}/{{name}}") for name in
                ("catenary.fmu", "catenary.fmu", "pantograph_2mass.fmu")]
        for fmu in fmus:
            if "line_file" not in fmu.var:  # the pantograph: getReal of an unknown reference
                assert fmu.exit()[0] == 0
                assert fmu.call(fmu.fmu.getReal, [{UNKNOWN_VR}])[0] == 3
                continue
            assert fmu.exit()[0] == 0
            assert all(status == 3 for _, status, _ in bad_calls(fmu))
        for fmu in fmus:
            fmu.close()
        print("done")
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", program], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout.strip() == "done", (done.returncode, done.stderr)


@pytest.mark.fmu
def test_two_first_builds_into_an_empty_folder(tmp_path):
    """Two processes that need the pantograph FMU of one empty folder at once: both succeed,
    one builds it and the other waits for that build and uses it (the build lock), and the
    archive has each member once (it had duplicates, or the second process failed, when both
    wrote into it)."""
    folder = tmp_path / "fmus"
    program = (
        "from master.registry import ensure_fmus; "
        "print(ensure_fmus(['pantograph_2mass.fmu'])['pantograph_2mass.fmu'])"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", program],
            env={**os.environ, "PANTOCAT_FMU_DIR": str(folder)},
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert sum("building" in err for _, err in outs) == 1, outs
    fmu = folder / "pantograph_2mass.fmu"
    assert all(out.strip() == str(fmu) for out, _ in outs), outs
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        assert len(names) == len(set(names))
        assert z.testzip() is None
    assert sorted(p.name for p in folder.iterdir()) == [".build.lock", "pantograph_2mass.fmu"]
