"""The stepping methods that ship with lipmjax: one module each, a plug-in like any other.

``previous`` (ZMP-phase stepping, eqs. 11-17 and 21) and ``proposed`` (LIPM-potential stepping,
eqs. 31-36). Each module holds its gains dataclass with their defaults, its swing stage, its
optional stability limits and its :class:`~lipmjax.core.stepping.SteppingMethod`; the one
registry line of each is its entry point in ``pyproject.toml`` (group ``lipmjax.methods``).
The registry itself is :mod:`lipmjax.core.stepping` (``names``, ``get``, ``register``,
``Method``), re-exported here.
"""

from lipmjax.core.stepping import Method, get, names, register, registered, unregister

__all__ = ["Method", "get", "names", "register", "registered", "unregister"]
