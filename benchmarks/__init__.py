"""Benchmark and check scripts (run as ``python benchmarks/<script>.py``; BENCHMARKS.md).

A package so that tests import the parts they share (``benchmarks.numpy_rollout``, the NumPy
baseline; ``benchmarks.check_engines``, the engine comparison) by name; pytest puts the
repository root on ``sys.path`` (``pythonpath`` in pyproject.toml).
"""
