"""lipmjax: JAX-vectorised push-recovery maps of LIPM-potential and ZMP-phase biped stepping.

The point-mass backend is ``lipmjax.rollout`` (``init`` / ``step`` / ``rollout``), the rigid body
``lipmjax.mjx`` (registry: ``lipmjax.backends``); both take a :class:`~lipmjax.params.Params` and
a :class:`~lipmjax.stepping.SteppingMethod` from the registry :mod:`lipmjax.methods`
(``Method.PREVIOUS``, ``Method["proposed"]``).
"""

from lipmjax.methods import Method
from lipmjax.params import ParameterError, Params, validate

__version__ = "0.1.0"

__all__ = ["Method", "ParameterError", "Params", "validate", "__version__"]
