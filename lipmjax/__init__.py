"""lipmjax: JAX-vectorised push-recovery maps of LIPM-potential and ZMP-phase biped stepping.

The point-mass backend is ``lipmjax.backends.point_mass`` (``init`` / ``step`` / ``rollout``), the rigid body
``lipmjax.backends.mjx`` (registry: ``lipmjax.backends``); both take a :class:`~lipmjax.core.params.Params` and
a :class:`~lipmjax.core.stepping.SteppingMethod` from the registry :mod:`lipmjax.methods`
(``Method.PREVIOUS``, ``Method["proposed"]``).
"""


import importlib

__version__ = "0.1.0"

# the names below are imported on first use (PEP 562), so that a module that needs no JAX
# (the figures, the CLI's checks, the drawing processes of lipmjax.viz.figure_pool) can be
# imported without importing JAX
_LAZY = {"Method": "lipmjax.methods", "ParameterError": "lipmjax.core.params",
         "Params": "lipmjax.core.params", "validate": "lipmjax.core.params"}

__all__ = ["Method", "ParameterError", "Params", "validate", "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lipmjax' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
