"""MuJoCo's C functions that edgecut's compiled code calls, through ``ctypes``.

The compiled physics step (:mod:`edgecut.sim.kernels`) runs a whole control period, every
physics step's ``mj_step1``, joint PID, tissue force and ``mj_step2``, inside one Numba
function, and the compiled IK step (:mod:`edgecut.robot.compiled`) its kinematics,
Jacobian and solve, so both call MuJoCo's C API directly: the functions below come from
the ``libmujoco`` shared library that the ``mujoco`` Python package ships, and take the
``mjModel*`` and ``mjData*`` of a world as integers (``MjModel._address``,
``MjData._address``). Nothing here is global state of MuJoCo's: unlike ``mjcb_control``,
each world passes its own pointers, so several worlds in one process and threaded
workers are safe.

Compiled code calls them through :data:`ccall`, a Numba intrinsic that calls a C function
at an address given at run time (:data:`ADDRESS`). A ctypes function object passed to a
Numba function instead costs microseconds per call to type, and one used as a global
cannot be cached on disk.

Pointers are declared as ``size_t``, which the C calling conventions of the 64-bit
platforms MuJoCo supports pass exactly as a pointer.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path
from typing import Any

import mujoco
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["ADDRESS", "FUNCTIONS", "MUJOCO_LIBRARY", "OBJECT_VELOCITY", "STEP1", "STEP2", "ccall"]


def _library_path() -> Path:
    """The ``libmujoco`` that the imported ``mujoco`` package loaded."""
    folder = Path(mujoco.__file__).parent
    pattern = {"win32": "mujoco*.dll", "darwin": "libmujoco*.dylib"}.get(
        sys.platform, "libmujoco.so*"
    )
    found = sorted(folder.glob(pattern))
    if not found:
        raise ImportError(
            f"edgecut's compiled physics step needs MuJoCo's C library beside the mujoco "
            f"package; found no {pattern!r} in {str(folder)!r}. Reinstall mujoco, or build "
            "CuttingEnv(physics='python')"
        )
    return found[0]


if ctypes.sizeof(ctypes.c_void_p) != ctypes.sizeof(ctypes.c_size_t):  # pragma: no cover
    raise ImportError("edgecut's compiled physics step needs a platform with size_t pointers")

MUJOCO_LIBRARY = _library_path()
"""Path of the shared library the functions below come from."""

_lib = ctypes.CDLL(str(MUJOCO_LIBRARY))

_P, _I, _D = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
_SIGNATURES: dict[str, tuple[Any, tuple[Any, ...]]] = {
    # name: (return type, argument types), as in MuJoCo's mujoco.h (pointers as size_t).
    "mj_step1": (None, (_P, _P)),
    "mj_step2": (None, (_P, _P)),
    "mj_objectVelocity": (None, (_P, _P, _I, _I, _P, _I)),
    "mj_kinematics": (None, (_P, _P)),
    "mj_comPos": (None, (_P, _P)),
    "mj_jacSite": (None, (_P, _P, _P, _P, _I)),
    "mju_mulMatMatT": (None, (_P, _P, _P, _I, _I, _I)),
    "mju_mulMatVec": (None, (_P, _P, _P, _I, _I)),
    "mju_mulMatTVec": (None, (_P, _P, _P, _I, _I)),
    "mju_cholFactor": (_I, (_P, _I, _D)),
    "mju_cholSolve": (None, (_P, _P, _P, _I)),
    "mju_negQuat": (None, (_P, _P)),
    "mju_mulQuat": (None, (_P, _P, _P)),
    "mju_quat2Vel": (None, (_P, _P, _D)),
    "mju_mat2Quat": (None, (_P, _P)),
}

FUNCTIONS: dict[str, Any] = {}
"""The ctypes functions above, by name, with their argument and return types set."""
ADDRESS: dict[str, int] = {}
"""Their addresses, for :data:`ccall`. A function whose ``int`` result is not needed is
called as ``void`` (the result register is ignored)."""
for _name, (_restype, _argtypes) in _SIGNATURES.items():
    _fn = getattr(_lib, _name)
    _fn.argtypes, _fn.restype = _argtypes, _restype
    FUNCTIONS[_name] = _fn
    ADDRESS[_name] = int(ctypes.cast(_fn, ctypes.c_void_p).value or 0)

STEP1 = ADDRESS["mj_step1"]
STEP2 = ADDRESS["mj_step2"]
OBJECT_VELOCITY = ADDRESS["mj_objectVelocity"]

_I64 = ir.IntType(64)
_I32 = ir.IntType(32)
_LLVM = {types.uint64: _I64, types.int32: _I32, types.float64: ir.DoubleType()}


@intrinsic
def _ccall(typingctx, function, args):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN201, ARG001
    """Call the ``void`` C function at address ``function`` with the tuple ``args``.

    Each element's Numba type is its C type: ``uint64`` a pointer (an address),
    ``int32`` an ``int``, ``float64`` a ``double``.
    """
    if not isinstance(function, types.Integer) or not isinstance(args, types.BaseTuple):
        return None
    if any(t not in _LLVM for t in args.types):  # type: ignore[attr-defined]
        return None
    signature = types.void(function, args)

    def codegen(context, builder, sig, values):  # type: ignore[no-untyped-def]  # noqa: ANN001, ANN202
        addr = context.cast(builder, values[0], sig.args[0], types.uint64)
        arg_types = sig.args[1].types
        fnty = ir.FunctionType(ir.VoidType(), [_LLVM[t] for t in arg_types])
        c_args = [builder.extract_value(values[1], i) for i in range(len(arg_types))]
        builder.call(builder.inttoptr(addr, fnty.as_pointer()), c_args)
        return context.get_dummy_value()

    return signature, codegen


ccall: Any = _ccall
"""Numba intrinsic: ``ccall(address, (arg, ...))`` calls ``void f(...)`` at ``address``.

Pointers go as ``np.uint64`` (``np.uint64(array.ctypes.data)``), ``int`` as ``np.int32``,
``double`` as ``float``.
"""
