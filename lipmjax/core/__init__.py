"""Layer 1, the core: the paper's equations and the shared stages of a control tick, pure JAX.

One module per stage, named after what it computes (docs/model.md maps each equation to its
function): ``dynamics`` (eqs. 1-3, 19-20, 29-30), ``support`` (eqs. 4-5), ``oscillator``
(eqs. 6-10), ``landing`` (eq. 18 and pedi2's rule), ``leg`` (the legs' bounds), ``push``,
``stepping`` (the protocol of a stepping method and the method registry), ``controller`` (one
tick), ``outcome`` (fall criteria as data), ``capture`` and ``limit`` (the closed-form
capturability limits and the ideal-controller limit), ``params`` (every parameter as frozen
pytree dataclasses; the methods' gain sections come from the registry), ``struct`` and ``vec``
(the dataclass decorator, 2-D / 3-D vectors) and ``fastmath``.

Imports only :mod:`lipmjax.runtime`; nothing here names a particular method or backend.
"""
