"""Frozen pytree dataclasses: the one state idiom of lipmjax (CONTRIBUTING.md).

Every numeric field is a traced array leaf (so ``vmap`` can batch it and ``grad`` can
differentiate it); fields declared with :func:`static_field` are pytree metadata (they change
shapes or control flow and are hashed into the jit cache key).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

from lipmjax.runtime import export_cache

T = TypeVar("T")


def static_field(**kwargs: Any) -> Any:
    """A dataclass field stored as pytree metadata rather than as a traced leaf."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Make ``cls`` a frozen dataclass registered as a JAX pytree, with ``.replace()``."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    data, meta = [], []
    for f in dataclasses.fields(cls):
        (meta if f.metadata.get("static") else data).append(f.name)
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)
    export_cache.register(cls)  # so traced programs over it can be stored (lipmjax.runtime.export_cache)

    def replace(self: T, **changes: Any) -> T:
        return dataclasses.replace(self, **changes)

    if "replace" not in cls.__dict__:  # a class may define its own (lipmjax.core.params.Params)
        cls.replace = replace  # type: ignore[attr-defined]
    return cls
