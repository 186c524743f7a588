"""Float64 numerics for the shape generators that give the same bits on every x86-64 machine of our kind.

Why this module exists: a seed must give the same mesh bytes everywhere, or a checkpoint cannot tell
whether it fits a catalog. Plain numpy does not guarantee that across CPUs:

* numpy chooses its float64 loops for ``sin``, ``cos``, ``tan``, ``exp``, ``arctan2`` and ``power``
  (``x ** 1.3``, and ``x ** 3`` too: only exponents 2, 0.5, 1, 0 and -1 take exact shortcuts) at run
  time by CPU feature. With AVX-512 (numpy's ``X86_V4`` target) they are SVML-based vector loops; on
  an AVX2 machine they call libm. The two differ in the last bit for some arguments.
* ``@`` / ``np.matmul``, ``np.dot`` and ``np.linalg.norm`` of a vector (no ``axis``) call OpenBLAS,
  whose kernel (SkylakeX, Haswell, ...) is also chosen by CPU and accumulates in its own order.

A 1-ulp difference in a rotation or a profile radius survives into the vertices (and can flip a
boolean's choice), so a seed-0 catalog built on an AVX2 machine hashed differently from one built on
an AVX-512 machine (measured here: 50 of 153 sample objects changed with numpy's AVX-512 loops
disabled, 65 with OpenBLAS's Haswell kernel as well).

What it does instead: transcendentals go element by element through Python's :mod:`math`, i.e. glibc's
libm, whose code path for a function is picked once by ifunc from FMA/AVX2 support (every AVX2 and
AVX-512 CPU has both, so they share it; a pre-Haswell CPU without FMA would not). Products and sums of
vectors and matrices are explicit multiplies and adds in index order (no BLAS, no reassociation).
``+ - * /``, ``np.sqrt``, ``x ** 2``, ``x ** 0.5``, ``np.cross``, ``np.cumsum``, ``np.interp``,
``np.radians`` and reductions along an axis are correctly rounded or fixed-order in numpy on every
target and stay as they are. Checked: all 51 categories x 3 seeds give byte-identical meshes with
numpy's default dispatch, with ``NPY_DISABLE_CPU_FEATURES="X86_V4"`` and with that plus
``OPENBLAS_CORETYPE=Haswell`` (``tests/kg/catalog/test_fingerprint.py`` checks a small catalog).

Use it for every transcendental, fractional or integer power (other than 2 and 0.5), dot product,
matrix product and vector norm in :mod:`ccfg.kg.catalog.shapes`::

    from ccfg.kg.catalog.shapes import exact as ex
    y = ex.sin(t)                 # not np.sin(t)
    w = ex.power(t, 1.3)          # not t ** 1.3
    d = ex.matmul(R, v)           # not R @ v
    n = ex.norm(v)                # not np.linalg.norm(v)

Cost: the arrays are small (tens to a few hundred numbers per call). Replaying the 42 221 calls that
generating 153 objects (51 categories x 3 seeds) makes took 0.74 s through this module and 0.41 s
through the numpy functions it replaces: 0.33 s more, under 2 % of the 20 s that generation took (a
loaded 2-core Xeon @ 2.0 GHz with AVX-512); the manifold3d booleans dominate.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Literal, TypeAlias, TypeGuard, cast, overload

import numpy as np

__all__ = ["arctan2", "cos", "dot", "exp", "matmul", "norm", "power", "sin", "tan"]

#: Typing follows numpy's: a Python (or numpy) float in gives a ``np.float64`` out; an array, list or tuple in
#: is typed as giving an array (a 0-d array in gives a ``np.float64``, as numpy's own functions do).
Scalar: TypeAlias = float | int
Array: TypeAlias = np.ndarray | list | tuple
ArrayLike: TypeAlias = Scalar | Array


def _all_scalars(args: Sequence[ArrayLike]) -> TypeGuard[Sequence[Scalar]]:
    return all(isinstance(a, (float, int)) for a in args)


def _elementwise(fn: Callable[..., float], *args: ArrayLike) -> np.ndarray | np.float64:
    """``fn`` applied to every element of the broadcast float64 arguments (a scalar in, a scalar out)."""
    if _all_scalars(args):
        return np.float64(fn(*(float(a) for a in args)))
    arrays: Sequence[np.ndarray] = [np.asarray(a, dtype=np.float64) for a in args]
    shapes = {a.shape for a in arrays if a.ndim}
    if not shapes:
        return np.float64(fn(*(float(a) for a in arrays)))
    if len(shapes) > 1:
        arrays = np.broadcast_arrays(*arrays)
    shape = max(shapes, key=len) if len(shapes) == 1 else arrays[0].shape
    size = math.prod(shape)
    flat = [itertools.repeat(float(a), size) if not a.ndim else a.ravel().tolist() for a in arrays]
    return np.fromiter(map(fn, *flat), dtype=np.float64, count=size).reshape(shape)


@overload
def sin(x: Scalar) -> np.float64: ...
@overload
def sin(x: Array) -> np.ndarray: ...
def sin(x: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise sine (libm)."""
    return _elementwise(math.sin, x)


@overload
def cos(x: Scalar) -> np.float64: ...
@overload
def cos(x: Array) -> np.ndarray: ...
def cos(x: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise cosine (libm)."""
    return _elementwise(math.cos, x)


@overload
def tan(x: Scalar) -> np.float64: ...
@overload
def tan(x: Array) -> np.ndarray: ...
def tan(x: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise tangent (libm)."""
    return _elementwise(math.tan, x)


@overload
def exp(x: Scalar) -> np.float64: ...
@overload
def exp(x: Array) -> np.ndarray: ...
def exp(x: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise exponential (libm; inf on overflow like numpy)."""
    try:
        return _elementwise(math.exp, x)
    except OverflowError:
        return _elementwise(_safe_exp, x)


@overload
def arctan2(y: Scalar, x: Scalar) -> np.float64: ...
@overload
def arctan2(y: Array, x: ArrayLike) -> np.ndarray: ...
@overload
def arctan2(y: ArrayLike, x: Array) -> np.ndarray: ...
def arctan2(y: ArrayLike, x: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise ``atan2(y, x)`` (libm)."""
    return _elementwise(math.atan2, y, x)


@overload
def power(x: Scalar, p: Scalar) -> np.float64: ...
@overload
def power(x: Array, p: ArrayLike) -> np.ndarray: ...
@overload
def power(x: ArrayLike, p: Array) -> np.ndarray: ...
def power(x: ArrayLike, p: ArrayLike) -> np.ndarray | np.float64:
    """Elementwise ``x ** p`` (libm ``pow``); numpy's answers where ``math.pow`` would raise (nan for a
    negative base with a fractional exponent, inf for 0 to a negative power or an overflow)."""
    try:
        return _elementwise(math.pow, x, p)
    except (ValueError, OverflowError):
        return _elementwise(_safe_pow, x, p)


def _safe_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _safe_pow(x: float, p: float) -> float:
    try:
        return math.pow(x, p)
    except OverflowError:
        return math.inf
    except ValueError:
        if x == 0.0:
            return math.inf
        return math.nan


def _dot_list(a: list[float], b: list[float]) -> float:
    """``a[0] * b[0] + a[1] * b[1] + ...`` left to right, in Python floats (IEEE double, like numpy's)."""
    total = a[0] * b[0]
    for i in range(1, len(a)):
        total = total + a[i] * b[i]
    return total


def dot(a: ArrayLike, b: ArrayLike) -> np.ndarray | np.float64:
    """Sum of products over the last axis, in index order: ``a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    + ...`` with the other axes broadcast. For vectors this is ``np.dot(a, b)``; for an (n, k) array and a
    k-vector it is ``np.dot(A, v)``, one value per row."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = a.shape[-1]
    if b.shape[-1] != n:
        raise ValueError(f"dot over axes of length {n} and {b.shape[-1]}")
    if a.ndim == 1 and b.ndim == 1:  # the common case, in Python floats: the same operations, faster
        return np.float64(_dot_list(a.tolist(), b.tolist()))
    acc = a[..., 0] * b[..., 0]
    for i in range(1, n):
        acc = acc + a[..., i] * b[..., i]
    return acc


def matmul(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """``a @ b`` without BLAS: each entry a sum of products in index order.

    ``a`` (..., n, k) or (k,), ``b`` (k,) or (k, m) or (..., k, m), as ``np.matmul``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim == 2 and b.ndim == 1 and a.shape[1] == len(b):  # a matrix times a vector (rotations)
        bl = b.tolist()
        return np.array([_dot_list(row, bl) for row in a.tolist()], dtype=np.float64)
    if a.ndim == 2 and b.ndim == 2 and a.shape[1] == b.shape[0]:  # small matrices
        cols = b.T.tolist()
        return np.array([[_dot_list(row, col) for col in cols] for row in a.tolist()], dtype=np.float64)
    if b.ndim == 1:
        # a stack of matrices times a vector; vector . vector (a np.float64, typed as an array like np.matmul's)
        return cast(np.ndarray, dot(a, b))
    if a.ndim == 1:
        return matmul(a[None, :], b)[..., 0, :]
    k = a.shape[-1]
    if b.shape[-2] != k:
        raise ValueError(f"matmul of {a.shape} and {b.shape}")
    acc = a[..., :, 0, None] * b[..., 0, None, :]
    for i in range(1, k):
        acc = acc + a[..., :, i, None] * b[..., i, None, :]
    return acc


@overload
def norm(x: ArrayLike, axis: None = None, keepdims: Literal[False] = False) -> np.float64: ...
@overload
def norm(x: ArrayLike, axis: int | None = None, keepdims: bool = False) -> np.ndarray: ...
def norm(x: ArrayLike, axis: int | None = None, keepdims: bool = False) -> np.ndarray | np.float64:
    """Euclidean norm: of all of ``x`` (``axis=None``) or along ``axis``; squares summed in index order
    (``math.sqrt`` and ``np.sqrt`` are both the correctly rounded IEEE square root)."""
    x = np.asarray(x, dtype=np.float64)
    if axis is None:
        v = x.ravel().tolist()
        total = np.float64(math.sqrt(_dot_list(v, v)))
        return total.reshape((1,) * x.ndim) if keepdims else total
    xm = x if axis in (-1, x.ndim - 1) else np.moveaxis(x, axis, -1)
    out = np.sqrt(dot(xm, xm))
    return np.expand_dims(out, axis) if keepdims else out
