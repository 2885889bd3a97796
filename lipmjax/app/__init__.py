"""The top layer, the applications: the command line and what only it does.

``entry`` (the ``lipmjax`` console script), ``cli`` (the commands), ``sweep_cli`` and
``tune_cli`` (``lipmjax sweep`` / ``plot`` / ``gap`` and ``lipmjax tune``), ``replay`` (one stored
row re-run through the sweep's own functions), ``common`` (argument helpers). The commands
import JAX and the sweep machinery inside their functions on purpose: ``lipmjax --help`` and
the input checks answer before JAX starts (docs/sweeps.md).
"""
