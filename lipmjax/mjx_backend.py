"""Deprecated alias of :mod:`lipmjax.mjx` (the MJX backend, now a package split by stage).

Kept so that saved notebooks and user code importing ``lipmjax.mjx_backend`` keep working;
new code imports ``lipmjax.mjx`` (or goes through :func:`lipmjax.backends.get`).
"""

from lipmjax.mjx import *  # noqa: F403
from lipmjax.mjx import __all__  # noqa: F401
