"""Vectors as one pytree leaf per component: :class:`Vec2` (x, y) and :class:`Vec3` (x, y, z).

Why not (2,) arrays: under ``vmap`` a (2,) array becomes a (batch, 2) array, and every
component access, ``stack`` and size-2 reduction of a tick is then an op of another shape
that XLA cannot fuse with the (batch,) ops around it. With one leaf per component every array
of a vmapped tick has the shape (batch,), so the whole control tick compiles into a few
elementwise loops (a few kernels per tick on the GPU; docs/performance.md).

Arithmetic is componentwise (``+ - * /``, ``**``, unary ``-``) with Vecs of the same kind or
with scalars / arrays that broadcast against every component. ``Vec2.of(a)`` splits an array
whose last axis is (x, y); ``.array()`` stacks the components back onto a last axis.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses

import jax
import jax.numpy as jnp

from lipmjax.core.struct import Struct, pytree_dataclass


class _Ops(Struct):
    """Componentwise arithmetic shared by Vec2 and Vec3."""

    __array_ufunc__ = None  # NumPy arrays defer to our reflected operators

    def parts(self):
        return tuple(getattr(self, f.name) for f in dataclasses.fields(self))

    def _zip(self, other, fn):
        if isinstance(other, type(self)):
            return type(self)(*(fn(a, b) for a, b in zip(self.parts(), other.parts())))
        if isinstance(other, _Ops):
            raise TypeError(f"cannot combine {type(self).__name__} with {type(other).__name__}")
        return type(self)(*(fn(a, other) for a in self.parts()))

    def __add__(self, o):
        return self._zip(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._zip(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._zip(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._zip(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._zip(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._zip(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._zip(o, lambda a, b: a / b)

    def __rtruediv__(self, o):
        return self._zip(o, lambda a, b: b / a)

    def __pow__(self, p):
        return self._zip(p, lambda a, b: a**b)

    def __neg__(self):
        return type(self)(*(-a for a in self.parts()))

    def dot(self, o):
        """Scalar product with a Vec of the same kind (mixing Vec2 and Vec3 is a TypeError:
        zipping their components would silently drop z)."""
        if type(o) is not type(self):
            raise TypeError(f"cannot take the dot product of {type(self).__name__} and "
                            f"{type(o).__name__}")
        return sum(a * b for a, b in zip(self.parts(), o.parts(), strict=True))

    def norm_sq(self):
        return self.dot(self)

    def array(self):
        """The components stacked on a new last axis: (..., 2) or (..., 3)."""
        return jnp.stack(jnp.broadcast_arrays(*self.parts()), axis=-1)

    def astype(self, dtype):
        return type(self)(*(jnp.asarray(a, dtype) for a in self.parts()))


@pytree_dataclass
class Vec2(_Ops):
    """A horizontal vector.

    Attributes:
      x: [unit of the quantity] world x (fore-aft).
      y: [unit of the quantity] world y (lateral, left positive).
    """

    x: jnp.ndarray
    y: jnp.ndarray

    @classmethod
    def of(cls, a) -> Vec2:
        """From an array whose last axis holds (x, y); a Vec2 is returned as is (inside a GPU
        kernel a (2,) parameter arrives as its components: :mod:`lipmjax.backends.kernel`)."""
        if isinstance(a, Vec2):
            return a
        a = jnp.asarray(a)
        return cls(a[..., 0], a[..., 1])


@pytree_dataclass
class Vec3(_Ops):
    """A spatial vector (world x, y, z; z up).

    Attributes:
      x, y, z: [unit of the quantity] world components.
    """

    x: jnp.ndarray
    y: jnp.ndarray
    z: jnp.ndarray

    @classmethod
    def of(cls, a) -> Vec3:
        """From an array whose last axis holds (x, y, z); a Vec3 is returned as is."""
        if isinstance(a, Vec3):
            return a
        a = jnp.asarray(a)
        return cls(a[..., 0], a[..., 1], a[..., 2])

    @property
    def xy(self) -> Vec2:
        return Vec2(self.x, self.y)


def where(cond, a, b):
    """``jnp.where`` on every leaf of two pytrees of the same structure (Vecs included)."""
    return jax.tree_util.tree_map(lambda u, v: jnp.where(cond, u, v), a, b)


def per_axis(fn, *args):
    """Apply an elementwise ``fn`` to the x components of the Vec arguments, then to the
    y (and z) components; non-Vec arguments are passed unchanged to every call. Returns a
    Vec of the results (of the arguments' kind)."""
    kinds = {type(a) for a in args if isinstance(a, _Ops)}
    if len(kinds) != 1:
        raise TypeError(f"per_axis needs Vec arguments of one kind, got {kinds or 'none'}")
    kind = kinds.pop()
    n = len(dataclasses.fields(kind))
    calls = [fn(*(a.parts()[i] if isinstance(a, _Ops) else a for a in args)) for i in range(n)]
    return kind(*calls)


_IN_KERNEL = contextvars.ContextVar("lipmjax_in_kernel", default=False)


@contextlib.contextmanager
def in_kernel():
    """Trace-time context: the code traced inside is the body of one GPU kernel
    (:mod:`lipmjax.backends.kernel`), so :func:`materialize` is the identity."""
    token = _IN_KERNEL.set(True)
    try:
        yield
    finally:
        _IN_KERNEL.reset(token)


def materialize(tree):
    """``tree`` unchanged, but computed once per tick on XLA CPU: a fusion boundary.

    XLA CPU fuses cheap elementwise producers into every consumer loop, so a value that many
    outputs of a tick depend on (the saturated ZMP, the new stance, the new COM state) is
    recomputed inside each of them: up to 3x the work of the tick (docs/performance.md). It
    also drops ``optimization_barrier`` before fusion. A divide is an *expensive* op to XLA,
    one it never duplicates, so dividing each float leaf by a 1 that XLA cannot fold,
    ``where(x == x, 1, 2)`` (x == x is false only for NaN, which stays NaN), makes the value the
    root of one loop whose result the consumers read. The value is exact (x / 1 == x; subnormals
    flush to zero as in any XLA CPU arithmetic). Only on
    CPU (``lax.platform_dependent``); other backends fuse with their own cost model and get
    ``tree`` as is, and so does code traced inside a GPU kernel (:func:`in_kernel`), where the
    platform is not a runtime choice.
    """
    if _IN_KERNEL.get():
        return tree

    def cpu(t):
        def leaf(x):
            if not jnp.issubdtype(x.dtype, jnp.floating):
                return x
            return x / jnp.where(x == x, 1.0, 2.0).astype(x.dtype)

        return jax.tree_util.tree_map(leaf, t)

    return jax.lax.platform_dependent(tree, cpu=cpu, default=lambda t: t)
