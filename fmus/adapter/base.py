"""What the FMU adapters share besides their values block: the pythonfmu 0.7.0 work-around,
the experiment's start time, ``set_real`` of the one input, building the core in
exitInitializationMode, and ``do_step``'s checks of the host's step and time.

:class:`SteppedSlave` goes before ``Fmi2Slave`` in an adapter's bases; the adapter names its
``model`` ("catenary", "pantograph") for the messages, its input's value reference
``_vr_input`` (kept in ``self._io.values[0]``), and keeps its core, which has ``dt`` and
``t``, in ``self._core``. Its ``do_step`` starts::

    n = self._steps_for(current_time, step_size)
    if not n:
        return False                      # logged (fmi2Discard)
    ...
    self._t_next = current_time + step_size

(``_steps_for`` answers at once when the host steps on exactly as at the last call).
"""

from __future__ import annotations

import ctypes
import math
import sys
from collections.abc import Callable
from typing import Any

from pythonfmu.enums import Fmi2Status


class SteppedSlave:
    """Mixin of the adapters (see the module docstring)."""

    model = "model"
    _step_size = None  # the last communication step accepted, and its number of core steps
    _steps_per_call = 0
    _t_next = None  # the time the next doStep starts at when the host steps on exactly
    _start_time = 0.0
    # declared for the type checker only (no class attributes): set by the adapter, or
    # Fmi2Slave's
    _core: Any  # the numerical core, None before exitInitializationMode
    _io: Any  # the adapter's fmus.adapter.values.FastIO
    _vr_input: int
    log: Callable[..., None]

    def __init_subclass__(cls, **kwargs):
        """Work-around for pythonfmu 0.7.0's binary, which on every fmi2Instantiate
        re-executes the adapter module's source in the module's globals and then calls
        Py_DECREF on that *borrowed* dict (``findClass``, PyModule_GetDict): one reference
        lost per instance, so the second instance of an FMU in one process crashed, or glibc
        aborted at exit ("corrupted double-linked list"). Every creation of a subclass (at
        import and at each re-execution) gives one reference back with Py_IncRef, owner-less
        like the one taken (a list holding the dict released it again at shutdown and
        corrupted the heap). The module's globals are then never freed, which they would not
        be before shutdown anyway."""
        super().__init_subclass__(**kwargs)
        # the globals the class statement runs in: the dict pythonfmu executes the script in
        # (sys.modules may hold another module of that name); the nearest caller whose
        # globals are the class's module (ABCMeta.__new__, in between, is in abc's)
        frame = sys._getframe(1)
        while frame is not None and frame.f_globals.get("__name__") != cls.__module__:
            frame = frame.f_back
        if frame is not None:
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(frame.f_globals))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def set_real(self, vrs, values):
        """The one input (``self._vr_input``, kept in ``self._io.values[0]``) directly; the
        rest through pythonfmu's registered setters. (With the C loader the input's
        fmi2SetReal does not reach Python at all.)"""
        if len(vrs) == 1 and vrs[0] == self._vr_input:
            self._io.values[0] = values[0]
        else:
            super().set_real(vrs, values)

    def _build_core(self, make):
        """``self._core = make()`` in exitInitializationMode; invalid parameters are logged
        (fmi2Error) and raised."""
        try:
            self._core = make()
        except (TypeError, ValueError) as err:
            self.log(f"invalid {self.model} parameters: {err}", Fmi2Status.error)
            raise

    def _steps_for(self, current_time: float, step_size: float) -> int:
        """Core steps for this doStep, after checking that the step is a whole multiple of the
        core's dt (relative 1e-9) and that the host's time is the core's; 0 when not (the
        reason logged as fmi2Discard). A host stepping on exactly (the same step, from where the
        last one ended) needs no checks."""
        if step_size == self._step_size and current_time == self._t_next:
            return self._steps_per_call
        core = self._core  # built: the guard (fmus.adapter.status) refuses an earlier doStep
        if step_size != self._step_size:
            n = round(step_size / core.dt) if math.isfinite(step_size) else 0
            if n < 1 or abs(n * core.dt - step_size) > 1e-9 * step_size:
                self.log(
                    f"communication step {step_size!r} s is not a positive whole multiple "
                    f"of the {self.model}'s dt = {core.dt!r} s (relative 1e-9); the nearest "
                    f"it accepts: {nearest_steps(step_size, core.dt)}; or change the "
                    "parameter dt",
                    Fmi2Status.discard,
                )
                return 0
            self._step_size, self._steps_per_call = step_size, n
        if current_time != self._t_next:
            expected = self._start_time + core.t
            if abs(current_time - expected) > 1e-9 * max(1.0, abs(expected)):
                self.log(
                    f"doStep at t = {current_time!r} s, but the {self.model} is at "
                    f"t = {expected!r} s (start {self._start_time!r} s + {core.t!r} s): a "
                    "step was skipped or repeated without restoring the FMU state",
                    Fmi2Status.discard,
                )
                return 0
        return self._steps_per_call


def nearest_steps(step_size: float, dt: float) -> str:
    """The whole multiples of ``dt`` nearest to ``step_size``, below and above (the one above
    alone where none is below), as text for a refusal: ``"0.0021 s (6 dt) or 0.00245 s (7 dt)"``."""
    k = math.floor(step_size / dt) if math.isfinite(step_size) and step_size > 0 else 0
    ks = [k, k + 1] if k >= 1 else [1]
    return " or ".join(f"{float(f'{m * dt:.12g}')!r} s ({m} dt)" for m in ks)
