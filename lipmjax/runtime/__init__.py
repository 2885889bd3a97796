"""Layer 0, the runtime: what must hold before and around JAX, and imports no other layer.

``envvars`` (every ``LIPMJAX_*`` environment variable, parsed with its allowed values),
``xla_flags`` (XLA flags that must be set before JAX starts), ``export_cache`` (traced programs
stored on disk and loaded instead of traced again).
"""
