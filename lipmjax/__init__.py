"""lipmjax: JAX-vectorised push-recovery maps of LIPM-potential and ZMP-phase biped stepping."""

from lipmjax.params import Params, ParameterError, validate
from lipmjax.controller import Method
from lipmjax.rollout import State, Trace, init, rollout, step

__version__ = "0.1.0"

__all__ = ["Method", "ParameterError", "Params", "State", "Trace", "init", "rollout", "step",
           "validate", "__version__"]
