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

:class:`FmiStatus` goes first in an adapter's bases (before ``SteppedSlave``); the adapter
names ``_state_key`` (its core's entry in the saved state), implements ``_restore_state``
(what ``_set_fmu_state`` does once the state is checked) and calls ``_status_init(resources)``
in ``__init__`` and ``_initialised()`` at the end of a successful exitInitializationMode.
"""

from __future__ import annotations

import ctypes
import functools
import json
import weakref
from collections.abc import Callable
from typing import Any, ClassVar

from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability

from fmus.adapter.values import loader_library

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


class _Refused(RuntimeError):
    """A call refused in an FMU without the C loader (pythonfmu answers fmi2Fatal)."""


def _guard(method: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` (the adapter's ``method``) answering every exception with :meth:`FmiStatus.
    _fail` (see the module docstring)."""
    fmi, refused = ENTRIES[method]

    @functools.wraps(fn)
    def guarded(self, *args):
        try:
            return fn(self, *args)
        except _Refused:
            raise
        except Exception as err:  # noqa: BLE001 - every exception: pythonfmu would be fatal
            self._fail(f"{fmi}: {self._why(method, args, err)}")
            return refused(*args)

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
        self._fixed_after_init = {}

    def _fail(self, message: str) -> None:
        """Refuse the present FMI call: log ``message`` (fmi2Error) and make the loader answer
        fmi2Error; without a loader raise (pythonfmu: fmi2Fatal)."""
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

    def _initialised(self) -> None:
        """From now on a fixed parameter may not change (FMI 2.0: only tunable parameters and
        inputs may be set after exitInitializationMode; these FMUs have no tunable one)."""
        self._fixed_after_init = {
            vr: v.name
            for vr, v in self.vars.items()
            if v.causality == Fmi2Causality.parameter and v.variability != Fmi2Variability.tunable
        }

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
        expected = {v.name for v in self.vars.values()} | {self._state_key}
        if not isinstance(state, dict) or set(state) != expected:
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
        try:
            self._restore_state(dict(state))
        except (KeyError, TypeError, ValueError, IndexError) as err:
            self._fail(f"fmi2SetFMUstate: the state does not fit the {self.model}: {err}")

    def _restore_state(self, state: dict) -> None:
        raise NotImplementedError
