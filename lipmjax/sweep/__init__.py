"""Sweeps: push-recovery maps of both methods from TOML configs (config -> scenario grid ->
chunked, sharded, resumable runner -> result table, manifest and heatmaps)."""

import importlib

__all__ = ["ConfigError", "SweepConfig", "load_config"]


def __getattr__(name: str):  # on first use (PEP 562): lipmjax.scenarios.axes needs no pydantic
    if name in __all__:
        return getattr(importlib.import_module("lipmjax.scenarios.config"), name)
    raise AttributeError(f"module 'lipmjax.sweep' has no attribute {name!r}")
