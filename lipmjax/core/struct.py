"""Frozen pytree dataclasses: the one state idiom of lipmjax (CONTRIBUTING.md).

Every numeric field is a traced array leaf (so ``vmap`` can batch it and ``grad`` can
differentiate it); fields declared with :func:`static_field` are pytree metadata (they change
shapes or control flow and are hashed into the jit cache key).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Self, TypeVar, dataclass_transform

import jax

from lipmjax.runtime import export_cache

T = TypeVar("T")


def static_field(**kwargs: Any) -> Any:
    """A dataclass field stored as pytree metadata rather than as a traced leaf."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


class Struct:
    """The base of every pytree dataclass: ``.replace()`` (a copy with fields replaced)."""

    def replace(self, **changes: Any) -> Self:
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field,))
def pytree_dataclass(cls: type[T]) -> type[T]:
    """Make ``cls`` a frozen dataclass registered as a JAX pytree, with ``.replace()``."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    data: list[str] = []
    meta: list[str] = []
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]  # (a dataclass by now)
        (meta if f.metadata.get("static") else data).append(f.name)
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)
    export_cache.register(cls)  # so traced programs over it can be stored (lipmjax.runtime.export_cache)

    if not issubclass(cls, Struct):
        raise TypeError(f"{cls.__name__}: a pytree dataclass derives from lipmjax.core.struct.Struct "
                        "(its .replace())")
    return cls
