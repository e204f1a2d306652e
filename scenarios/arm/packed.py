"""Many arrays in two flat buffers, so that a compiled kernel takes two arguments instead of
thirty: numba checks the type of every argument on every call (a few tenths of a microsecond
each), which was most of the cost of a one-state collision check.

:func:`pack` stores each array in the float buffer (floating-point arrays) or the integer buffer
(integer and boolean arrays) and writes a header into the integer buffer; inside a kernel,
``f1(fb, ib, k)`` … ``i3(fb, ib, k)`` give the ``k``-th array back as a view of its rank (no copy),
``scalar(fb, ib, k)`` a number. The views are made over the buffer's memory directly
(:func:`numba.carray`) and hold no reference to it, which its owner keeps alive: a slice or a
``reshape`` costs tens of nanoseconds (a reference count, a C call), and a kernel makes dozens.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

#: Header entries per array: kind (0 float, 1 integer), offset, three dimensions.
_HEAD = 5


def pack(arrays: list) -> tuple[np.ndarray, np.ndarray]:
    """``(floats, ints)``: the arrays (up to rank 3; Python numbers are rank 0) in that order."""
    arrays = [np.asarray(a) for a in arrays]
    head = np.zeros((len(arrays), _HEAD), np.int64)
    floats, ints = [], []
    n_f, n_i = 0, len(arrays) * _HEAD
    for k, a in enumerate(arrays):
        if a.ndim > 3:
            raise ValueError(f"pack: array {k} has rank {a.ndim} (at most 3)")
        dims = (list(a.shape) + [1, 1, 1])[:3]
        if a.dtype.kind == "f":
            head[k] = (0, n_f, *dims)
            floats.append(a.astype(np.float64).ravel())
            n_f += a.size
        else:
            head[k] = (1, n_i, *dims)
            ints.append(a.astype(np.int64).ravel())
            n_i += a.size
    fb = np.concatenate(floats + [np.zeros(1)])
    ib = np.concatenate([head.ravel()] + ints)
    return np.ascontiguousarray(fb), np.ascontiguousarray(ib)


@intrinsic
def _at(typingctx, buffer, offset):
    """A pointer to ``buffer[offset]`` (a C-contiguous 1-D array)."""
    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(array.data, [args[1]])
    return types.CPointer(buffer.dtype)(buffer, offset), codegen


@numba.njit(cache=True, inline="always")
def _span(ib, k):
    h = k * _HEAD
    return ib[h + 1], ib[h + 2], ib[h + 3], ib[h + 4]


@numba.njit(cache=True, inline="always")
def f1(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(fb, o), a)


@numba.njit(cache=True, inline="always")
def f2(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(fb, o), (a, b))


@numba.njit(cache=True, inline="always")
def f3(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(fb, o), (a, b, c))


@numba.njit(cache=True, inline="always")
def i1(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(ib, o), a)


@numba.njit(cache=True, inline="always")
def i2(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(ib, o), (a, b))


@numba.njit(cache=True, inline="always")
def i3(fb, ib, k):
    o, a, b, c = _span(ib, k)
    return numba.carray(_at(ib, o), (a, b, c))


@numba.njit(cache=True, inline="always")
def scalar(fb, ib, k):
    """A rank-0 entry (float or integer) as a float."""
    h = k * _HEAD
    return fb[ib[h + 1]] if ib[h] == 0 else float(ib[ib[h + 1]])
