"""``lipmjax tune``: grow a stepping method's recoverable region by tuning its gains
(docs/tune.md). ``config`` (the TOML, validated before any work), ``objective`` (push sets,
the smooth objective of :mod:`lipmjax.backends.margin` and its gradient, hard labels, constraints),
``optimizers`` (gradient / cmaes / random on one rollout budget), ``run`` (the run and its
files), ``plot`` (the convergence figure, no JAX), ``cli`` (the entry point)."""
