"""Sweeps: push-recovery maps of both methods from TOML configs (config -> scenario grid ->
chunked, sharded, resumable runner -> result table, manifest and heatmaps)."""

from lipmjax.sweep.config import ConfigError, SweepConfig, load_config

__all__ = ["ConfigError", "SweepConfig", "load_config"]
