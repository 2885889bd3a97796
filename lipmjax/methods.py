"""The registry of stepping methods (:class:`lipmjax.stepping.SteppingMethod`), by name.

Configs (``sweep.methods``), the CLI (``--method``), result tables and the rollout functions
name methods through this table; adding a method is one module that defines its
``SteppingMethod`` and one line in ``_BUILT_IN`` (or a call of :func:`register`, as a plug-in or
a test does). ``Method`` gives the registered methods by attribute (``Method.PREVIOUS``), by
item (``Method["previous"]``) and by iteration.
"""

from __future__ import annotations

from lipmjax import previous, proposed
from lipmjax.stepping import SteppingMethod

_BUILT_IN = (previous.METHOD, proposed.METHOD)
_REGISTRY: dict[str, SteppingMethod] = {m.name: m for m in _BUILT_IN}


def register(method: SteppingMethod, replace: bool = False) -> SteppingMethod:
    """Add ``method`` to the registry (its name lower case); returns it. A name that is taken
    is an error unless ``replace``."""
    if method.name != method.name.lower() or not method.name.isidentifier():
        raise ValueError(f"method name {method.name!r}: must be a lower-case identifier")
    if method.name in _REGISTRY and not replace and _REGISTRY[method.name] is not method:
        raise ValueError(f"a stepping method named {method.name!r} is already registered")
    _REGISTRY[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a registered method (built-ins included; for tests and plug-ins)."""
    _REGISTRY.pop(name.lower(), None)


def names() -> tuple[str, ...]:
    """The registered method names, built-ins first."""
    return tuple(_REGISTRY)


def get(method: str | SteppingMethod) -> SteppingMethod:
    """The method of that name (case-insensitive), or ``method`` itself if it is one."""
    if isinstance(method, SteppingMethod):
        return method
    try:
        return _REGISTRY[str(method).lower()]
    except KeyError:
        raise ValueError(f"unknown stepping method {method!r}; registered: "
                         f"{', '.join(names())}") from None


class _Methods:
    """The registry as a namespace: ``Method.PREVIOUS``, ``Method["previous"]``, iteration."""

    def __getattr__(self, name: str) -> SteppingMethod:
        if name.startswith("__"):
            raise AttributeError(name)
        try:
            return get(name)
        except ValueError as err:
            raise AttributeError(str(err)) from None

    def __getitem__(self, name: str) -> SteppingMethod:
        return get(name)

    def __iter__(self):
        return iter(tuple(_REGISTRY.values()))

    def __repr__(self) -> str:
        return f"<stepping methods: {', '.join(names())}>"


Method = _Methods()
