"""fmi2Error instead of fmi2Fatal: how the adapters refuse an FMI call.

pythonfmu 0.7.0's binary answers fmi2OK when the adapter's method returns and fmi2Fatal when
it raises, whatever the exception (``PySlaveInstance::handle_py_exception`` throws its
``fatal_error``); only ``do_step`` can fail otherwise (False: fmi2Discard). FMI 2.0 reserves
fmi2Fatal for "the model computations are irreparably corrupted for all FMU instances", which
bad parameters, an unknown value reference or a bad saved state are not. Worse, before it
throws, pythonfmu releases its references to the adapter object, its class and its log queue
but keeps the pointers: the next call on the instance, its fmi2FreeInstance or the exit of the
process then reads freed memory (a host with two instances segfaulted at exit). So an adapter
refuses a call with :meth:`FmiStatus._fail`: it logs the reason (status fmi2Error, category
``logStatusError``), calls ``pantocat_fail()`` of the FMU's C loader
(``fmus/native/loader.c``) and returns normally; the loader then answers the call with
fmi2Error and the instance stays usable. Where the FMU has no loader (the build could not add
one), ``_fail`` raises instead and the call fails with fmi2Fatal, as pythonfmu does, after
giving pythonfmu's three objects the reference it is about to release (so that the instance's
later calls, its fmi2FreeInstance and the exit find them alive).

The calls refused this way: ``fmi2ExitInitializationMode`` with invalid parameters (the
adapter's own check), ``fmi2Set{Real,Integer,Boolean,String}`` of a fixed parameter after
exitInitializationMode (none is tunable: the change would be silently ignored),
``fmi2DeSerializeFMUstate`` of bytes that are no saved state of the FMU, ``fmi2SetFMUstate`` of
a state that does not fit it, and the catenary's ``fmi2DoStep`` whose state became non-finite
or blew up (the adapter's ``do_step`` then returns False, which alone would be fmi2Discard).
Every other exception raised in a method that pythonfmu's binary calls (:data:`ENTRIES`: an
unknown value reference or one of another type in ``fmi2Get*`` / ``fmi2Set*``, a parameter
value the core's checks did not foresee, a defect) is refused the same way by the guard that
:meth:`FmiStatus.__init_subclass__` puts around each of them: fmi2Error, the FMI function and
the reason logged, and a getter's values NaN (Real), 0, false or "".

The same guard keeps FMI 2.0's co-simulation state machine (the standard's "State Machine of
Calling Sequence from Master to Slave", section 4.2.4 as recalled: not checked against the
standard's text here, unverified): the instance is instantiated, in
initialization mode, initialized (stepComplete) or terminated (:data:`PHASES`), and a call that
FMI 2.0 does not allow in that state (:data:`ALLOWED`: fmi2EnterInitializationMode a second
time, fmi2ExitInitializationMode without it, fmi2SetupExperiment after it, fmi2DoStep before
fmi2ExitInitializationMode or after fmi2Terminate, fmi2Set* after fmi2Terminate, fmi2Get* before
fmi2EnterInitializationMode, a second fmi2Terminate) is refused with :meth:`FmiStatus._fail`
before the adapter's method runs, the call and the state named ("fmi2DoStep after
fmi2Terminate: ..."); the instance stays in its state. A call that succeeds moves it on
(:data:`NEXT`); a refused one does not. fmi2Reset starts a new adapter object (pythonfmu),
instantiated again; a saved FMU state holds the state of the machine and fmi2SetFMUstate
restores it. Not modelled: FMI 2.0's error state (after fmi2Error the instance stays usable,
as above) and stepFailed (a step refused with fmi2Discard can be retried).

:class:`FmiStatus` goes first in an adapter's bases (before ``SteppedSlave``); the adapter
names ``_state_key`` (its core's entry in the saved state), implements ``_restore_state``
(what ``_set_fmu_state`` does once the state is checked) and calls ``_status_init(resources)``
in ``__init__``.
"""

from __future__ import annotations

import ctypes
import functools
import json
import weakref
from collections.abc import Callable
from typing import Any, ClassVar

from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from .values import loader_library

_SETTERS = {
    "set_real": "fmi2SetReal",
    "set_integer": "fmi2SetInteger",
    "set_boolean": "fmi2SetBoolean",
    "set_string": "fmi2SetString",
}
_GETTERS = {
    "get_real": ("fmi2GetReal", float("nan")),
    "get_integer": ("fmi2GetInteger", 0),
    "get_boolean": ("fmi2GetBoolean", False),
    "get_string": ("fmi2GetString", ""),
}
#: The adapter methods pythonfmu's binary calls: method -> (FMI function, the answer of a
#: refused call from its arguments). The C loader answers each of these FMI functions with
#: fmi2Error where the adapter called pantocat_fail (fmus/native/loader.py: OWN).
ENTRIES: dict[str, tuple[str, Callable[..., Any]]] = {
    "setup_experiment": ("fmi2SetupExperiment", lambda *a: None),
    "enter_initialization_mode": ("fmi2EnterInitializationMode", lambda: None),
    "exit_initialization_mode": ("fmi2ExitInitializationMode", lambda: None),
    "do_step": ("fmi2DoStep", lambda *a: False),
    "terminate": ("fmi2Terminate", lambda: None),
    **{m: (f, lambda vrs, _v=v: [_v] * len(vrs)) for m, (f, v) in _GETTERS.items()},
    **{m: (f, lambda vrs, values: None) for m, f in _SETTERS.items()},
    # refused again by _set_fmu_state, which names this reason
    "_get_fmu_state": ("fmi2GetFMUstate", lambda: {"_pantocat_invalid": "fmi2GetFMUstate failed"}),
    "_set_fmu_state": ("fmi2SetFMUstate", lambda state: None),
}

#: FMI 2.0's co-simulation states that the adapters keep apart, in the order a run passes them
INSTANTIATED, INITIALIZATION_MODE, INITIALIZED, TERMINATED = range(4)
PHASES = {
    INSTANTIATED: ("instantiated", "before fmi2EnterInitializationMode"),
    INITIALIZATION_MODE: ("in initialization mode", "in initialization mode"),
    INITIALIZED: ("initialized", "after fmi2ExitInitializationMode"),
    TERMINATED: ("terminated", "after fmi2Terminate"),
}
_ACCESS = {INITIALIZATION_MODE, INITIALIZED, TERMINATED}
_SET = {INSTANTIATED, INITIALIZATION_MODE, INITIALIZED}
_ANY = set(PHASES)
#: method of :data:`ENTRIES` -> (the states in which FMI 2.0 allows its FMI function, when
#: that is in words)
ALLOWED: dict[str, tuple[set[int], str]] = {
    "setup_experiment": ({INSTANTIATED}, "before fmi2EnterInitializationMode"),
    "enter_initialization_mode": ({INSTANTIATED}, "once, after fmi2Instantiate or fmi2Reset"),
    "exit_initialization_mode": ({INITIALIZATION_MODE}, "once, after fmi2EnterInitializationMode"),
    "do_step": ({INITIALIZED}, "between fmi2ExitInitializationMode and fmi2Terminate"),
    "terminate": ({INITIALIZED}, "once, after fmi2ExitInitializationMode"),
    **{m: (_ACCESS, "from fmi2EnterInitializationMode on") for m in _GETTERS},
    **{m: (_SET, "before fmi2Terminate") for m in _SETTERS},
    "_get_fmu_state": (_ANY, "in every state"),
    "_set_fmu_state": (_ANY, "in every state"),
}
#: method -> the state that a call of it which succeeded leaves the instance in
NEXT = {
    "enter_initialization_mode": INITIALIZATION_MODE,
    "exit_initialization_mode": INITIALIZED,
    "terminate": TERMINATED,
}
#: what moves an instance on from each state
_MOVES = {
    INSTANTIATED: "fmi2EnterInitializationMode",
    INITIALIZATION_MODE: "fmi2ExitInitializationMode",
}
#: the saved FMU state's entry for the state of the machine
_PHASE_KEY = "_fmi_phase"


class _Refused(RuntimeError):
    """A call refused in an FMU without the C loader (pythonfmu answers fmi2Fatal)."""


def _guard(method: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` (the adapter's ``method``) answering every exception with :meth:`FmiStatus.
    _fail` (see the module docstring)."""
    fmi, refused = ENTRIES[method]
    allowed, _ = ALLOWED[method]
    after = NEXT.get(method)

    @functools.wraps(fn)
    def guarded(self, *args):
        phase = self._phase
        if phase is not None and phase not in allowed:
            self._fail(self._out_of_order(method, phase))
            return refused(*args)
        failures = self._failures
        try:
            result = fn(self, *args)
        except _Refused:
            raise
        except Exception as err:  # noqa: BLE001 - every exception: pythonfmu would be fatal
            self._fail(f"{fmi}: {self._why(method, args, err)}")
            return refused(*args)
        if after is not None and self._failures == failures:
            self._enter(after)
        return result

    guarded._fmi_guarded = True  # type: ignore[attr-defined]
    return guarded


class FmiStatus:
    """Mixin of the adapters (see the module docstring)."""

    model = "model"
    _state_key = "_core_state"
    # per adapter class (pythonfmu makes a class per instance): the loader's pantocat_fail
    # and the instance, for the class-level fmi2DeSerializeFMUstate
    _class_fail: ClassVar[Callable[[], None] | None] = None
    _class_owner: ClassVar[Any] = None
    _fail_hook: Callable[[], None] | None = None
    _fixed_after_init: dict[int, str] = {}  # noqa: RUF012 - replaced per instance
    # the state of FMI 2.0's machine (PHASES); None in __init__, before _status_init (pythonfmu
    # reads each variable's start value through the getters as it registers it)
    _phase: int | None = None
    _failures = 0  # the calls refused so far (_fail)
    _io: Any  # the adapter's fmus.adapter.values.FastIO
    # pythonfmu's
    vars: Any
    log: Callable[..., None]
    _get_log_queue: Callable[[], Any]

    def __init_subclass__(cls, **kwargs):
        """Guard each method of :data:`ENTRIES` of the class (pythonfmu makes a new class at
        each fmi2Instantiate: each is guarded once)."""
        super().__init_subclass__(**kwargs)
        for method in ENTRIES:
            fn = getattr(cls, method)
            if not getattr(fn, "_fmi_guarded", False):
                setattr(cls, method, _guard(method, fn))

    def _why(self, method: str, args: tuple, err: Exception) -> str:
        """The reason of an exception in ``method`` for the log: for a getter or a setter the
        value reference that is unknown or of another type, else the exception."""
        if method in _GETTERS or method in _SETTERS:
            fmi = _GETTERS[method][0] if method in _GETTERS else _SETTERS[method]
            kind = fmi[len("fmi2Get") :]
            for vr in args[0]:
                var = self.vars.get(vr)
                if var is None:
                    return (
                        f"value reference {vr} is no variable of the {self.model} FMU (its "
                        "modelDescription.xml lists the variables and their references)"
                    )
                if type(var).__name__ != kind:
                    return (
                        f"value reference {vr} is the {type(var).__name__} variable "
                        f"{var.name!r}, not {'an' if kind[0] in 'AEIOU' else 'a'} {kind}; use "
                        f"{fmi[:7]}{type(var).__name__}"
                    )
        text = f"{type(err).__name__}: {err}"
        return text if len(text) <= 300 else text[:300] + " ..."

    def _status_init(self, resources: str) -> None:
        lib = loader_library(resources, fast_path=False)
        hook = getattr(lib, "pantocat_fail", None) if lib is not None else None
        if hook is not None:
            hook.restype = None
            hook.argtypes = []
        self._fail_hook = hook
        cls = type(self)
        cls._class_fail = hook
        cls._class_owner = weakref.ref(self)
        self._enter(INSTANTIATED)

    def to_xml(self, *args, **kwargs):
        """pythonfmu's builder reads each start value through the getters of an instance it
        made itself (no FMI call, the state machine not started)."""
        phase, self._phase = self._phase, None
        try:
            return super().to_xml(*args, **kwargs)  # type: ignore[misc]
        finally:
            self._phase = phase

    def _out_of_order(self, method: str, phase: int) -> str:
        """Why ``method`` is refused in state ``phase``, and what to call instead."""
        fmi = ENTRIES[method][0]
        allowed, when = ALLOWED[method]
        state, where = PHASES[phase]
        if min(allowed) < phase:
            fix = "fmi2Reset to start again"
        else:
            fix = "call " + " and ".join(_MOVES[p] for p in range(phase, min(allowed)))
            fix += " first"
        return (
            f"{fmi} {where}: FMI 2.0 allows {fmi} only {when}; refused, the instance stays "
            f"{state} ({fix})"
        )

    def _enter(self, phase: int) -> None:
        """The instance is in ``phase`` from now on. Initialized: a fixed parameter may not
        change any more (FMI 2.0: only tunable parameters and inputs may be set after
        exitInitializationMode; these FMUs have no tunable one). Terminated: the loader no
        longer answers fmi2SetReal of the inputs itself, so that the guard refuses it."""
        self._phase = phase
        self._fixed_after_init = (
            {
                vr: v.name
                for vr, v in self.vars.items()
                if v.causality == Fmi2Causality.parameter
                and v.variability != Fmi2Variability.tunable
            }
            if phase == INITIALIZED
            else {}
        )
        if phase == TERMINATED:
            self._io.deactivate()

    def _fail(self, message: str) -> None:
        """Refuse the present FMI call: log ``message`` (fmi2Error) and make the loader answer
        fmi2Error; without a loader raise (pythonfmu: fmi2Fatal)."""
        self._failures += 1
        self.log(message, Fmi2Status.error)
        if self._fail_hook is None:
            self._keep_for_pythonfmu()
            raise _Refused(message)
        self._fail_hook()

    def _keep_for_pythonfmu(self) -> None:
        """pythonfmu 0.7.0, when a call raises, releases one reference each to this object,
        its class and its log queue and keeps using them (later calls, fmi2FreeInstance,
        which releases them again): give each one reference first, owner-less (the objects
        then live until the process ends)."""
        for obj in (self, type(self), self._get_log_queue()):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))

    def _set(self, which: str, vrs, values) -> None:
        fixed = self._fixed_after_init
        if fixed and not fixed.keys().isdisjoint(vrs):
            asked = {fixed[vr]: v for vr, v in zip(vrs, values, strict=False) if vr in fixed}
            now = {fixed[vr]: self.vars[vr].getter() for vr in vrs if vr in fixed}
            names = list(asked)
            self._fail(
                f"{_SETTERS[which]}: {', '.join(f'{n} = {asked[n]!r}' for n in names)} refused: "
                f"{'it is a fixed parameter' if len(names) == 1 else 'they are fixed parameters'}"
                f" of the {self.model}, which cannot change after exitInitializationMode "
                f"(the FMU goes on with {', '.join(f'{n} = {now[n]!r}' for n in names)}); set "
                "it before exitInitializationMode, or fmi2Reset and initialise again"
            )
            return
        getattr(super(), which)(vrs, values)  # unknown or mistyped vrs: the guard's (_why)

    def set_real(self, vrs, values):
        self._set("set_real", vrs, values)

    def set_integer(self, vrs, values):
        self._set("set_integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("set_boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("set_string", vrs, values)

    # ------------------------------------------------------------------ saved states
    def _get_fmu_state(self):
        state = super()._get_fmu_state()  # type: ignore[misc]
        state[_PHASE_KEY] = self._phase
        return state

    @classmethod
    def _fmu_state_from_bytes(cls, state: bytes) -> dict[str, Any]:
        why = ""
        try:
            value = json.loads(state.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as err:
            why = f"{type(err).__name__}: {err}"
        else:
            if isinstance(value, dict) and cls._state_key in value:
                return value
            why = f"no {cls._state_key!r} entry"
        message = (
            f"fmi2DeSerializeFMUstate: the {len(state)} bytes given are no serialized state "
            f"of the {cls.model} FMU ({why}); give bytes from its fmi2SerializeFMUstate"
        )
        owner = cls._class_owner() if cls._class_owner is not None else None
        if owner is not None:
            owner.log(message, Fmi2Status.error)
        if cls._class_fail is None:
            if owner is not None:
                owner._keep_for_pythonfmu()
            raise ValueError(message)
        cls._class_fail()
        return {"_pantocat_invalid": message}  # refused again by fmi2SetFMUstate

    def _set_fmu_state(self, state) -> None:
        expected = {v.name for v in self.vars.values()} | {self._state_key, _PHASE_KEY}
        if (
            not isinstance(state, dict)
            or set(state) != expected
            or state[_PHASE_KEY] not in tuple(PHASES)
        ):
            have = set(state) if isinstance(state, dict) else set()
            detail = state.get("_pantocat_invalid") if isinstance(state, dict) else None
            self._fail(
                "fmi2SetFMUstate: not a state of this FMU"
                + (
                    f" ({detail})"
                    if detail
                    else f" (missing {sorted(expected - have)[:3]}, unknown "
                    f"{sorted(have - expected)[:3]})"
                )
            )
            return
        state = dict(state)
        phase = state.pop(_PHASE_KEY)
        try:
            self._restore_state(state)
        except (KeyError, TypeError, ValueError, IndexError) as err:
            self._fail(f"fmi2SetFMUstate: the state does not fit the {self.model}: {err}")
            return
        self._enter(phase)

    def _restore_state(self, state: dict) -> None:
        raise NotImplementedError
