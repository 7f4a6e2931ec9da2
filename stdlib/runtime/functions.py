"""What the functions compiled from a Modelica algorithm call (``mdlsim.compiler.function_source``
writes them; generated modules carry their text): 1-based ranges, Modelica's array products and
matrix literals, ``String(x)``, assertions, and :func:`elementwise`, which calls a function of
one point over the whole arrays of the NumPy flavours.

A function's relations generate no events (Modelica 8.5): the function is called as it is, at
whatever points the solver asks for.
"""
from __future__ import annotations

import ctypes
import warnings

import numpy as np

from ..common import SimulationError
from . import external_objects
from .external_objects import new_object  # noqa: F401 (generated constructors call it)


def loop_range(start, stop, step=1):
    """The values of the Modelica range ``start:step:stop`` (both ends included): Python ints
    where all three are integers, else floats."""
    if all(float(v).is_integer() for v in (start, stop, step)):
        start, stop, step = int(start), int(stop), int(step)
        if step == 0:
            return []
        return list(range(start, stop + (1 if step > 0 else -1), step))
    count = int(np.floor((stop - start) / step + 1e-12)) + 1 if step != 0 else 0
    return [start + k * step for k in range(max(count, 0))]


def range_array(start, stop, step=1) -> np.ndarray:
    """``start:step:stop`` as an array (a range used as a value)."""
    return np.array(loop_range(start, stop, step), dtype=float)


def _position(k, size: int) -> int:
    value = float(k)
    if not value.is_integer():
        raise SimulationError(f"the subscript {value:g} is not an integer")
    if not 1 <= value <= size:
        raise SimulationError(f"index {int(value)} is out of its bounds 1..{size}")
    return int(value) - 1


def at(array, *subscripts):
    """The NumPy index of ``array[subscripts]`` for Modelica's 1-based subscripts, each checked
    against its bounds (NumPy would wrap a negative one around); a slice or an index array
    (from :func:`index_range`) is already 0-based."""
    shape = np.shape(array)
    if len(subscripts) > len(shape):
        raise SimulationError(f"{len(subscripts)} subscripts of an array of {len(shape)} dimension(s)")
    for k, size in zip(subscripts, shape):
        if isinstance(k, np.ndarray) and k.size and not (0 <= k.min() and k.max() < size):
            raise SimulationError(f"the subscripts {k.min() + 1}..{k.max() + 1} are out of the bounds 1..{size}")
    return tuple(k if isinstance(k, (slice, np.ndarray)) else _position(k, size)
                 for k, size in zip(subscripts, shape))


def index_range(start, stop, step=1) -> np.ndarray:
    """The 0-based positions of the 1-based subscript range ``start:step:stop``."""
    return np.array([int(k) - 1 for k in loop_range(start, stop, step)], dtype=int)


def mul(a, b):
    """Modelica's ``*`` (10.6.4): a product with a scalar element-wise, vector*vector the scalar
    product, matrix*vector, vector*matrix and matrix*matrix the matrix products."""
    if np.ndim(a) == 0 or np.ndim(b) == 0:
        return a * b
    return np.matmul(a, b)


def matrix(rows) -> np.ndarray:
    """``[a, b; c, d]``: scalars as 1x1 blocks, vectors as columns, then concatenated (10.4.2)."""
    def block(v):
        v = np.asarray(v, dtype=float)
        return v.reshape(1, 1) if v.ndim == 0 else v.reshape(-1, 1) if v.ndim == 1 else v
    return np.block([[block(v) for v in row] for row in rows])


def string(value, significant_digits: int = 6) -> str:
    """``String(x)`` of a number (``significantDigits``, 6 by default)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{float(value):.{int(significant_digits)}g}"


def check(condition, message: str, warning: bool, where: str) -> None:
    """``assert(condition, message[, level])`` of a function, ``where`` its place."""
    if condition:
        return
    if warning:
        warnings.warn(f"assertion ({where}): {message}", stacklevel=2)
        return
    raise SimulationError(f"assertion failed ({where}): {message}")


def endless_loop(where: str, bound: int) -> SimulationError:
    """The error of a while-loop that has run ``bound`` times (``where``: its place and owner)."""
    return SimulationError(f"the while-loop at {where} has run {bound} times without ending: an endless loop "
                           "(its condition stays true)")


def unassigned(function: str, output: str) -> SimulationError:
    return SimulationError(f"function '{function}' returns without assigning its output '{output}'")


def _inputs(shapes, flat):
    """The inputs of a function from its arguments' elements: scalars, and arrays of ``shapes``."""
    out, k = [], 0
    for shape in shapes:
        size = int(np.prod(shape)) if shape else 1
        out.append(flat[k] if not shape else np.array(flat[k:k + size], dtype=float).reshape(shape))
        k += size
    return out


def elementwise(fn, output, shapes, *flat):
    """``fn(*inputs)[output[0]][output[1:]]`` at every point of the arguments (the NumPy flavours
    evaluate whole trajectories at once): ``flat`` are the elements of the inputs, in order, each
    a number or an array of points, ``shapes`` the shape of each input (``()``: a scalar)."""
    values = np.broadcast_arrays(*[np.asarray(np.real(a), dtype=float) for a in flat])   # (complex probes)
    points = values[0].shape if values else ()
    if not points:
        return _pick(fn(*_inputs(shapes, [float(v) for v in values])), output)
    out = np.empty(points)
    for point in np.ndindex(points):
        out[point] = _pick(fn(*_inputs(shapes, [float(v[point]) for v in values])), output)
    return out


def _pick(outputs, output):
    value = outputs[output[0]]
    return float(np.asarray(value)[tuple(output[1:])]) if len(output) > 1 else float(value)


#: the C types of the arguments of external functions (Modelica 12.9.1): by value, arrays by address
_C_TYPES = {"double": ctypes.c_double, "int": ctypes.c_int, "size_t": ctypes.c_size_t,
            "double*": ctypes.POINTER(ctypes.c_double), "int*": ctypes.POINTER(ctypes.c_int),
            "double&": ctypes.POINTER(ctypes.c_double), "int&": ctypes.POINTER(ctypes.c_int),
            "void*": ctypes.c_void_p}
_RESULT_TYPES = {"double": ctypes.c_double, "int": ctypes.c_int, "void": None, "void*": ctypes.c_void_p}
_C_FUNCTIONS: dict = {}


def c_function(library: str, name: str, result: str, arguments: tuple):
    """The C function ``name`` of the shared library ``library`` (loaded once), typed."""
    key = (library, name)
    if key not in _C_FUNCTIONS:
        try:
            fn = getattr(ctypes.CDLL(library), name)
        except (OSError, AttributeError) as exc:
            raise SimulationError(f"the external C function '{name}' cannot be loaded from {library}: {exc} "
                                  "(compile the model again)") from None
        fn.restype = _RESULT_TYPES[result]
        fn.argtypes = [_C_TYPES[a] for a in arguments]
        _C_FUNCTIONS[key] = (fn, result, tuple(arguments))
    return _C_FUNCTIONS[key]


def c_call(function, *args) -> list:
    """Call a :func:`c_function` on Modelica values: its result (unless void), then the values of
    the outputs it writes through pointers (``double&``, ``int&``), in order."""
    fn, result, kinds = function
    values, written, keep = [], [], []
    for kind, a in zip(kinds, args):
        if kind in ("double*", "int*"):
            array = np.ascontiguousarray(a, dtype=np.float64 if kind == "double*" else np.intc)
            keep.append(array)
            values.append(array.ctypes.data_as(_C_TYPES[kind]))
        elif kind == "void*":
            values.append(external_objects.pointer(a))
        elif kind in ("double&", "int&"):
            cell = (ctypes.c_double if kind == "double&" else ctypes.c_int)()
            written.append(cell)
            values.append(ctypes.pointer(cell))
        else:
            values.append(float(a) if kind == "double" else int(a))
    value = fn(*values)
    return ([value] if result != "void" else []) + [cell.value for cell in written]
