"""Pinocchio's C++ algorithms behind a C ABI, for loops that numba compiles.

``shim.cpp`` is built on first use with the system's C++ compiler against the headers and
library of the installed ``pin`` wheel (Eigen from ``cmeel-eigen``), into a cache folder keyed by
everything the build depends on, and loaded into the process so that numba code can call its
functions by name (:mod:`iiobs.native.calls`). Without a compiler the build fails once, with the
reason kept in :func:`unavailable_reason`, and iiobs runs its Python loop instead.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

import pinocchio as pin

SOURCE = Path(__file__).with_name("shim.cpp")

#: Set once per process by :func:`load`: the loaded library, or why there is none.
_state: dict = {}


def _prefix() -> Path:
    # the pin wheel installs under <prefix>/lib/pythonX.Y/site-packages/pinocchio
    return Path(pin.__file__).resolve().parents[4]


def _eigen_dir(prefix: Path) -> Path | None:
    for candidate in (prefix / "include" / "eigen3", Path("/usr/include/eigen3")):
        if (candidate / "Eigen" / "Core").is_file():
            return candidate
    return None


def compile_command(source: Path, output: Path) -> list[str]:
    """The g++ command building ``source`` into a shared library (raises if it cannot be)."""
    prefix = _prefix()
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if cxx is None:
        raise RuntimeError("no C++ compiler (g++ or c++) on PATH")
    if not (prefix / "include" / "pinocchio").is_dir():
        raise RuntimeError(f"no Pinocchio headers under {prefix / 'include'} (the pin wheel's)")
    eigen = _eigen_dir(prefix)
    if eigen is None:
        raise RuntimeError("no Eigen headers (pip install cmeel-eigen, or apt-get install "
                           "libeigen3-dev)")
    lib = prefix / "lib"
    # Pinocchio's joint variant needs more alternatives than Boost's preprocessed limits, and
    # PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION links the library's own instances of the
    # algorithms (as pinocchio's CMake config does), so the build only instantiates the glue.
    return [cxx, "-O3", "-DNDEBUG", "-std=c++17", "-fPIC", "-shared", "-w",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
            "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
            "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", str(source), "-o", str(output),
            f"-I{prefix / 'include'}", f"-I{eigen}", f"-L{lib}", f"-Wl,-rpath,{lib}",
            "-lpinocchio_default", "-lboost_serialization"]


def cache_dir() -> Path:
    """Where built libraries live: ``$IIOBS_NATIVE_DIR``, else ~/.cache/iiobs/native."""
    env = os.environ.get("IIOBS_NATIVE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "iiobs" / "native"


def library_path() -> Path:
    """The library's path for this source, Pinocchio build and compiler command."""
    digest = hashlib.sha256()
    digest.update(SOURCE.read_bytes())
    digest.update(pin.__version__.encode())
    digest.update(" ".join(compile_command(SOURCE, Path("out"))).encode())
    return cache_dir() / f"iiobs_shim_{digest.hexdigest()[:16]}.so"


def build(verbose: bool = False) -> Path:
    """Build the library unless it is in the cache; returns its path. Raises RuntimeError."""
    path = library_path()
    if path.is_file():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    if verbose:
        print(f"building {path.name} (Pinocchio's C++ behind a C ABI; a few minutes, once)...",
              file=sys.stderr, flush=True)
    start = time.perf_counter()
    # built beside its final name and renamed: processes building at once never see half a file
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=path.parent)
    os.close(fd)
    try:
        done = subprocess.run(compile_command(SOURCE, Path(tmp)), capture_output=True, text=True)
        if done.returncode != 0:
            errors = [line for line in done.stderr.splitlines() if "error" in line]
            raise RuntimeError(f"building {SOURCE.name} failed: "
                               f"{(errors or done.stderr.splitlines() or ['?'])[0][:300]}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    if verbose:
        print(f"built in {time.perf_counter() - start:.0f} s: {path}", file=sys.stderr)
    return path


def load(verbose: bool = True) -> bool:
    """Build (once, saying so on stderr if ``verbose``) and load the library into the
    process; False, with :func:`unavailable_reason` set, when that is not possible.
    ``IIOBS_NATIVE=0`` disables it."""
    if "ok" in _state:
        return _state["ok"]
    if os.environ.get("IIOBS_NATIVE", "1") == "0":
        _state.update(ok=False, reason="disabled by IIOBS_NATIVE=0")
        return False
    try:
        path = build(verbose)
        import llvmlite.binding as llvm

        llvm.load_library_permanently(str(path))
        lib = ctypes.CDLL(str(path))
    except (RuntimeError, OSError) as exc:
        _state.update(ok=False, reason=str(exc))
        return False
    lib.iiobs_create.restype = ctypes.c_int64
    lib.iiobs_create.argtypes = [ctypes.c_char_p, ctypes.c_int64]
    lib.iiobs_destroy.argtypes = [ctypes.c_int64]
    _state.update(ok=True, reason=None, lib=lib, path=path)
    return True


def unavailable_reason() -> str | None:
    """Why the compiled library cannot be used (None when it can)."""
    load()
    return _state["reason"]


def _fingerprint(model: pin.Model) -> tuple:
    """What a caller may still change on a model after loading it (gravity, rotor inertia,
    link inertias, limits): a handle made before such a change is not reused."""
    inertias = tuple((i.mass, *i.lever, *i.inertia.flat) for i in model.inertias)
    return (tuple(model.gravity.linear), tuple(model.armature), inertias,
            tuple(model.lowerPositionLimit), tuple(model.upperPositionLimit))


def handle(model: pin.Model) -> int:
    """A C++ copy of ``model`` with its own data, kept alive as long as ``model`` is; the
    integer to pass to :mod:`iiobs.native.calls`. Call :func:`load` first."""
    cache = _state.setdefault("handles", weakref.WeakKeyDictionary())
    fingerprint = _fingerprint(model)
    known = cache.get(model)
    if known is not None and known[1] == fingerprint:
        return known[0]
    text = model.saveToString().encode()
    lib = _state["lib"]
    h = int(lib.iiobs_create(text, len(text)))
    if h == 0:
        raise RuntimeError("the C++ side could not read the serialised model")
    cache[model] = (h, fingerprint)
    weakref.finalize(model, lib.iiobs_destroy, h)
    return h


#: What :func:`floor` times, in the order the library reports them.
FLOOR_CALLS = ("aba", "rnea", "gravity", "crba", "frame_jacobian", "frame_position")


def floor(model: pin.Model, q, v, tau, frame: int, calls: int = 20000) -> dict[str, float]:
    """Microseconds per call of each of :data:`FLOOR_CALLS`, timed in C++ (median of 7 runs of
    ``calls`` calls) at configuration ``q`` (nq), ``v``, ``tau``: the floor of any loop over
    Pinocchio. Call :func:`load` first."""
    import numpy as np

    lib = _state["lib"]
    lib.iiobs_floor.argtypes = [ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p,
                                ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p]
    arrays = [np.ascontiguousarray(x, dtype=float) for x in (q, v, tau)]
    out = np.zeros(len(FLOOR_CALLS))
    lib.iiobs_floor(handle(model), *(a.ctypes.data for a in arrays), int(frame), int(calls),
                    out.ctypes.data)
    return dict(zip(FLOOR_CALLS, out.tolist()))
