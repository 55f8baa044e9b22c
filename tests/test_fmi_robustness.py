"""Raw FMI calls with bad arguments or out of order, and two first builds at once (issue 29,
classes 2 and 11, and FMI 2.0's state machine).

A host's mistake (an unknown value reference, one of another type, a parameter value that
makes the line file unreadable) answers fmi2Error with the reason logged, never fmi2Fatal,
and the instance steps on afterwards; a process that made such calls on two instances exits
cleanly. A call that FMI 2.0's co-simulation state machine does not allow in the instance's
state (fmi2DoStep after fmi2Terminate, a second fmi2EnterInitializationMode, ...) answers
fmi2Error with the call and the state logged, and the instance goes on from its state. Two
processes that need the FMUs of an empty folder at once both get them: one builds, the other
waits for it and uses its FMU, and the archive is whole."""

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
    # the first is now the line reader's own refusal (the parameters' check), the second an
    # exception that no check foresees (the guard names the FMI function)
    for bad, start, why in (
        (str(not_a_table), "invalid catenary parameters: ", "[catenary]: 5 is not a table"),
        ("x" * 5000, "fmi2ExitInitializationMode: ", "File name too long"),
    ):
        assert fmu.set("line_file", bad) == (OK, [])
        status, lines = fmu.exit()
        assert status == ERROR and len(lines) == 1, (bad[:20], lines)
        assert lines[0].startswith(start) and why in lines[0], lines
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


#: (name, the calls before, the call out of order, the start of its logged line, the calls
#: after: allowed, each answers fmi2OK), each from fmi2Reset
OUT_OF_ORDER = [
    ("enter after exit", "setup enter exit", "enter",
     "fmi2EnterInitializationMode after fmi2ExitInitializationMode: ", "step step"),
    ("enter twice", "setup enter", "enter",
     "fmi2EnterInitializationMode in initialization mode: ", "exit step"),
    ("setup in init mode", "setup enter", "setup",
     "fmi2SetupExperiment in initialization mode: ", "exit step"),
    ("setup after exit", "setup enter exit step", "setup",
     "fmi2SetupExperiment after fmi2ExitInitializationMode: ", "step"),
    ("exit without enter", "setup", "exit",
     "fmi2ExitInitializationMode before fmi2EnterInitializationMode: ", "enter exit step"),
    ("step before init", "setup", "step",
     "fmi2DoStep before fmi2EnterInitializationMode: ", "enter exit step"),
    ("step in init mode", "setup enter", "step", "fmi2DoStep in initialization mode: ",
     "exit step"),
    ("terminate in init mode", "setup enter", "terminate",
     "fmi2Terminate in initialization mode: ", "exit step terminate"),
    ("get before enter", "setup", "get", "fmi2GetReal before fmi2EnterInitializationMode: ",
     "enter get exit step"),
    ("step after terminate", "setup enter exit step terminate", "step",
     "fmi2DoStep after fmi2Terminate: ", "get"),
    ("set after terminate", "setup enter exit step terminate", "set",
     "fmi2SetReal after fmi2Terminate: ", "get"),
    ("terminate twice", "setup enter exit step terminate", "terminate",
     "fmi2Terminate after fmi2Terminate: ", "get"),
    ("exit after terminate", "setup enter exit step terminate", "exit",
     "fmi2ExitInitializationMode after fmi2Terminate: ", "get"),
]  # fmt: skip
#: the FMUs' communication steps (one core step each) and the input: value reference name
STEP = {"catenary": CATENARY_STEP, "pantograph_2mass": 7e-4}
INPUT = {"catenary": "head_displacement", "pantograph_2mass": "contact_force"}
_INSTANCES: dict[str, Instance] = {}


class Sequence:
    """FMI calls by name on one instance, from fmi2Reset, the doStep times counted."""

    def __init__(self, fmu: Instance, name: str):
        self.fmu, self.h, self.t = fmu, STEP[name], 0.0
        self.vr = fmu.var[INPUT[name]].valueReference
        self.set_value = 0.0

    def call(self, what: str) -> tuple[int, list[str]]:
        f = self.fmu.fmu
        if what == "step":
            status = self.fmu.call(f.doStep, self.t, self.h)
            self.t += self.h if status[0] == OK else 0.0
            return status
        if what == "set":
            self.set_value += 1e-3
            return self.fmu.call(f.setReal, [self.vr], [self.set_value])
        calls = {
            "setup": (f.setupExperiment, 0.0),
            "enter": (f.enterInitializationMode,),
            "exit": (f.exitInitializationMode,),
            "terminate": (f.terminate,),
            "get": (f.getReal, [self.vr]),
        }
        return self.fmu.call(*calls[what])


@pytest.fixture(scope="module")
def instances(all_fmus):
    """One instance of each FMU for all the sequences of this module (each starts with
    fmi2Reset)."""
    yield lambda name: _INSTANCES.setdefault(name, Instance(all_fmus / f"{name}.fmu"))
    for fmu in _INSTANCES.values():
        fmu.close()
    _INSTANCES.clear()


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(STEP))
@pytest.mark.parametrize(
    "before, bad, logged, after", [s[1:] for s in OUT_OF_ORDER], ids=[s[0] for s in OUT_OF_ORDER]
)
def test_calls_out_of_order_are_errors_and_the_instance_goes_on(
    instances, name, before, bad, logged, after
):
    """Each call out of order was answered fmi2OK and did what it could (a second
    exitInitializationMode rebuilt the core, setupExperiment moved the start time of a running
    instance, doStep after fmi2Terminate stepped on); now it is fmi2Error with one line naming
    the call and the state, and the instance goes on from its state: the allowed calls after
    it answer fmi2OK (a value set before fmi2Terminate is kept)."""
    fmu = instances(name)
    assert fmu.call(fmu.fmu.reset) == (OK, [])
    seq = Sequence(fmu, name)
    for what in before.split():
        assert seq.call(what) == (OK, []), what
    kept = fmu.fmu.getReal([seq.vr])[0] if "terminate" in before else None
    status, lines = seq.call(bad)
    assert status == ERROR and len(lines) == 1 and lines[0].startswith(logged), (status, lines)
    assert "FMI 2.0 allows" in lines[0], lines
    for what in after.split():
        assert seq.call(what) == (OK, []), what
    if kept is not None:
        assert fmu.fmu.getReal([seq.vr])[0] == kept
    assert seq.t == STEP[name] * (before + " " + after).split().count("step")


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(STEP))
def test_a_saved_state_restores_the_state_of_the_machine(instances, name):
    """fmi2SetFMUstate of a state saved while initialized, after fmi2Terminate: the instance
    steps on from it; of a state saved in initialization mode: it is in initialization mode
    again (doStep refused, exitInitializationMode allowed)."""
    fmu = instances(name)
    f = fmu.fmu
    assert fmu.call(f.reset) == (OK, [])
    seq = Sequence(fmu, name)
    for what in "setup enter".split():
        assert seq.call(what) == (OK, [])
    in_init = f.getFMUstate()
    for what in "exit step".split():
        assert seq.call(what) == (OK, [])
    running = f.deSerializeFMUstate(f.serializeFMUstate(f.getFMUstate()))
    assert seq.call("terminate") == (OK, [])
    assert fmu.call(f.setFMUstate, running) == (OK, [])
    assert seq.call("step") == (OK, [])
    assert fmu.call(f.setFMUstate, in_init) == (OK, [])
    assert seq.call("step")[0] == ERROR
    assert seq.call("exit") == (OK, [])
    for state in (in_init, running):
        f.freeFMUstate(state)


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
