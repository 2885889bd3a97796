"""Layer 4, the scenarios: what a study asks, before anything runs.

``axes`` (the push axes, one self-describing row each), ``grid`` (the mixed-radix scenario
grid), ``jitter`` (the counter-based replica jitter), ``config`` (the sweep config schema),
``tune_config`` (the tuning config schema, sharing the sweep's push checks), ``slices``
(``where`` slices of a table) and ``mapinfo`` (what a map shows: its grid, labels and the
physical limit's lines; no matplotlib).
"""
