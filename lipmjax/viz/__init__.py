"""Layer 5, the drawing: matplotlib from DataFrames and NumPy arrays; never imports JAX or
:mod:`lipmjax.sweep` (a sweep's report hands figure jobs, :class:`lipmjax.io.figures.Figure`, to
:mod:`~lipmjax.viz.figure_pool`).

``plotting`` (maps, loci, shared panels), ``figure_pool`` (the drawing processes),
``tune_plot`` (a tuning run's convergence figure).
"""
