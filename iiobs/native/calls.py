"""The library's functions as numba sees them: called by symbol name from compiled code, so
numba's on-disk cache stays valid across processes. :func:`iiobs.native.load` must have run
before any function that uses them is first called. Pointers are passed as ``arr.ctypes.data``
(an integer, which the x86-64 and AArch64 C ABIs pass exactly as a pointer)."""

from numba import types

_h, _p = types.int64, types.intp

#: aba(handle, q, v, tau, out_a)
aba = types.ExternalFunction("iiobs_aba", types.void(_h, _p, _p, _p, _p))
#: rnea(handle, q, v, a, out_tau)
rnea = types.ExternalFunction("iiobs_rnea", types.void(_h, _p, _p, _p, _p))
#: gravity(handle, q, out_g)
gravity = types.ExternalFunction("iiobs_gravity", types.void(_h, _p, _p))
#: crba(handle, q, out_M): both triangles
crba = types.ExternalFunction("iiobs_crba", types.void(_h, _p, _p))
#: frame_jacobian(handle, q, frame, out_J (3 x nv, column-major), out_position)
frame_jacobian = types.ExternalFunction("iiobs_frame_jacobian",
                                        types.void(_h, _p, types.int64, _p, _p))
#: frame_position(handle, q, frame, out_position)
frame_position = types.ExternalFunction("iiobs_frame_position", types.void(_h, _p, types.int64, _p))
