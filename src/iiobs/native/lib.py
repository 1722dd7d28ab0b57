"""The engine's C ABI for ctypes, its loading (:func:`library`), and :class:`Native`, the Python
side of one of its components.

A component's parameters and state are named in its C++ constructor (``engine.hpp``); here
they are set by keyword and read as numpy views of the C++ memory, by those names. A refusal
of the engine here is a fault of iiobs (what reaches it is checked first): an
:class:`~iiobs.errors.EngineError`.
"""

from __future__ import annotations

import ctypes
import weakref
from ctypes import POINTER, c_char_p, c_double, c_int, c_int64, c_void_p
from typing import Any

import numpy as np

from ..errors import EngineError

_P = c_void_p
_I = c_int64

#: name -> (result type, argument types)
_SIGNATURES = {
    "iiobs_create": (_I, [c_char_p, _I]),
    "iiobs_clone": (_I, [_I]),
    "iiobs_destroy": (None, [_I]),
    "iiobs_model_nv": (_I, [_I]),
    "iiobs_aba": (None, [_I, _P, _P, _P, _P]),
    "iiobs_rnea": (None, [_I, _P, _P, _P, _P]),
    "iiobs_gravity": (None, [_I, _P, _P]),
    "iiobs_crba": (None, [_I, _P, _P]),
    "iiobs_frame_jacobian": (None, [_I, _P, _I, _P, _P]),
    "iiobs_frame_position": (None, [_I, _P, _I, _P]),
    "iiobs_frame_pose_jacobian": (None, [_I, _P, _I, _P, _P, _P]),
    "iiobs_frame_placement": (None, [_I, _P, _I, _P, _P]),
    "iiobs_floor": (None, [_I, _P, _P, _P, _I, _I, _P]),
    "iiobs_coupling_floor": (None, [_P, _I, _I, _P, _P, _I, _P]),
    "iiobs_new": (_P, [c_char_p, _I, _I]),
    "iiobs_delete": (None, [_P]),
    "iiobs_type": (c_char_p, [_P]),
    "iiobs_set": (c_int, [_P, c_char_p, _P, _I]),
    "iiobs_view": (POINTER(c_double), [_P, c_char_p, POINTER(_I)]),
    "iiobs_names": (_I, [_P, c_int, c_char_p, _I]),
    "iiobs_check": (_I, [_P, c_char_p, _I]),
    "iiobs_estimator_reset": (c_int, [_P, _P, _P]),
    "iiobs_estimator_step": (c_int, [_P, _P, _P, c_double, _P]),
    "iiobs_estimator_compensate": (None, [_P, _P]),
    "iiobs_estimator_model": (None, [_P, _I]),
    "iiobs_estimator_replay": (None, [_P, _I, _P, _P, _P, _P]),
    "iiobs_estimator_observer_log": (None, [_P, _P, _P, _P]),
    "iiobs_observer_gains": (c_int, [_P, c_double, c_double, c_double, _P]),
    "iiobs_observer_derivative": (c_int, [_P, _P, _P, _P, _P]),
    "iiobs_observer_projection": (c_double, [c_double, c_double, c_double]),
    "iiobs_friction_torque": (None, [_P, _P, _P]),
    "iiobs_wall_force": (None, [_P, _P, c_double, c_double, _P, _P, _P]),
    "iiobs_sensor_rows": (None, [_P, _I]),
    "iiobs_sensor_start": (None, [_P, _P, _P, _I]),
    "iiobs_sensor_read": (c_double, [_P, c_double, _P, _P, _I]),
    "iiobs_sensor_torque": (None, [_P, _P, _I]),
    "iiobs_channel_rows": (None, [_P, _I]),
    "iiobs_channel_send": (c_int, [_P, c_double, _P, c_double, c_double, c_double]),
    "iiobs_channel_receive": (c_int, [_P, c_double, c_double, _P]),
    "iiobs_channel_length": (_I, [_P]),
    "iiobs_channel_needed": (None, [_P, _I, _I, c_double, _P, _P, _P]),
    "iiobs_run_handles": (None, [_P, c_int, _I, _I]),
    "iiobs_run_attach": (c_int, [_P, c_char_p, _P]),
    "iiobs_run_prepare": (c_int, [_P]),
    "iiobs_run_ready": (_I, [_P, c_char_p, _I]),
    "iiobs_run_rows": (None, [_P, _I]),
    "iiobs_run_start": (None, [_P]),
    "iiobs_run_sense": (None, [_P, _I]),
    "iiobs_run_estimate": (None, [_P, _I, c_int]),
    "iiobs_run_act": (None, [_P, _I]),
    "iiobs_run_step": (None, [_P, _I]),
    "iiobs_run_stage_times": (None, [_P, _I, _I, _P]),
    "iiobs_run_hold_force": (None, [_P, c_int, _I, _P]),
    "iiobs_runs_advance": (None, [_P, _I, _I, _I]),
    "iiobs_log_columns": (_I, [c_char_p, _I]),
    "iiobs_log_merge": (None, [_I, _I, c_int, _P, _P, _P, _P, _I, _P]),
    "iiobs_codes": (_I, [c_char_p, _I]),
}


class Library:
    """The loaded library: its functions as attributes, without the ``iiobs_`` prefix."""

    def __init__(self, dll: ctypes.CDLL) -> None:
        self.dll = dll
        for name, (restype, argtypes) in _SIGNATURES.items():
            fn = getattr(dll, name)
            fn.restype, fn.argtypes = restype, argtypes
            setattr(self, name[len("iiobs_") :], fn)

    def __getattr__(self, name: str) -> Any:
        # the functions are set in __init__ from _SIGNATURES; this is reached only for others
        raise AttributeError(f"the engine's library has no function iiobs_{name}")

    def text(self, fn, *args) -> str:
        """A string the library writes through a (buffer, capacity) pair at the end of args."""
        size = fn(*args, None, 0)
        buf = ctypes.create_string_buffer(size + 1)
        fn(*args, buf, size + 1)
        return buf.value.decode()


#: Set once per process by :func:`library`.
_state: dict = {}


def library(verbose: bool = True) -> Library:
    """The engine, built if needed (progress on stderr when ``verbose``) and loaded once per
    process; EngineError, in one line, when it cannot be."""
    if "lib" in _state:
        return _state["lib"]
    if "error" in _state:
        raise EngineError(_state["error"])
    from .build import BuildError, build, dependencies

    try:
        import pinocchio  # noqa: F401  (its libraries first: the engine links to them)

        for dep in dependencies():
            ctypes.CDLL(str(dep), mode=ctypes.RTLD_GLOBAL)
        path = build(verbose)
        lib = Library(ctypes.CDLL(str(path)))
    except (BuildError, OSError) as exc:
        _state["error"] = f"iiobs's engine cannot be built or loaded: {exc}"
        raise EngineError(_state["error"]) from None
    _state.update(lib=lib, path=path)
    return lib


def library_file() -> str:
    """Where the loaded library is."""
    library()
    return str(_state["path"])


class Native:
    """Owner of one C++ component: created with ``type`` for ``nv`` joints (``handle``: a
    model, for model-based estimators), freed with this object."""

    def __init__(self, type_: str, nv: int, handle: int = 0) -> None:
        self.lib = library()
        ptr = self.lib.new(type_.encode(), int(nv), int(handle))
        if not ptr:
            raise EngineError(f"the engine has no component '{type_}'")
        self.ptr = ptr
        weakref.finalize(self, self.lib.delete, ptr)

    def set(self, **values) -> None:
        """Set named parameters (numbers, or sequences for vectors)."""
        for name, value in values.items():
            arr = np.ascontiguousarray(np.atleast_1d(np.asarray(value, float)))
            code = self.lib.set(self.ptr, name.encode(), arr.ctypes.data, arr.size)
            if code == 1:
                raise EngineError(
                    f"{self.type}: no parameter '{name}' (parameters: {self.names()})"
                )
            if code == 2:
                raise EngineError(f"{self.type}: {name} has the wrong size ({arr.size})")
            if code == 3:
                raise EngineError(f"{self.type}: {name} is state, not a parameter")
            if code == 4:
                raise EngineError(f"{self.type}: {self.lib.text(self.lib.check, self.ptr)}")

    def view(self, name: str) -> np.ndarray:
        """The named state or parameter as a numpy view of the C++ memory (valid until the
        component resizes it). The view keeps this component alive: memory it reads is never
        freed under it."""
        size = _I()
        data = self.lib.view(self.ptr, name.encode(), ctypes.byref(size))
        if size.value < 0:
            raise EngineError(f"{self.type}: no state '{name}'")
        if size.value == 0:
            return np.zeros(0)
        buffer = (ctypes.c_double * size.value).from_address(ctypes.addressof(data.contents))
        buffer._owner = self  # type: ignore[attr-defined]  # the array's base holds it
        return np.ctypeslib.as_array(buffer)

    def get(self, name: str) -> float:
        return float(self.view(name)[0])

    def names(self, settable: bool = True) -> str:
        return self.lib.text(self.lib.names, self.ptr, int(settable)).replace(",", ", ")

    @property
    def type(self) -> str:
        """The engine's name of this component (``run``, ``sensor``, ``observer``, ...)."""
        return self.lib.type(self.ptr).decode()
