"""Traced programs kept across runs (``jax.export``), beside JAX's persistent compilation cache.

JAX's persistent compilation cache (opt-in: ``JAX_COMPILATION_CACHE_DIR``) spares a second run
XLA's compilation, but each process still traces and lowers every function in Python: on 2 CPU
cores about 2 s per method for a sweep's chunk function and 1 s for its unpushed cycle. While
that cache is on, :func:`compile` also keeps each program it is given as a serialized
``jax.export.Exported`` in ``DIR/lipmjax-exported/``. A later run with the same key
deserializes the program instead of tracing it, and compiles it (a compilation-cache hit).

The key holds everything a trace depends on: lipmjax's own files (a hash of every module and
of the rigid-body model, so any edit starts afresh), the versions of JAX, jaxlib, NumPy and
MuJoCo/MJX, the platform and devices, JAX's numeric configuration (x64, matmul precision), the
caller's static arguments, and the tree, shapes and dtypes of the arguments. The arrays' values are not
in it: every leaf is an argument of the program, never a constant baked into it. A program
that ``jax.export`` cannot serialize (a GPU kernel's custom call, a host callback) is compiled
the usual way and not stored. Entries are small (tens of kB); deleting the folder is always
safe.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import pickle
import sys
from functools import cache
from pathlib import Path
from typing import Any

FOLDER = "lipmjax-exported"
CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"


def default_cache_dir() -> Path:
    """Where :func:`use_default_cache` puts JAX's persistent compilation cache:
    ``$XDG_CACHE_HOME/lipmjax/jax`` (``~/.cache/lipmjax/jax`` without XDG_CACHE_HOME)."""
    root = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "lipmjax" / "jax"


def use_default_cache() -> str | None:
    """Turn JAX's persistent compilation cache on in :func:`default_cache_dir` unless the user
    chose otherwise, before the first compilation (the rigid-body sweeps call it: their programs
    take minutes to compile on a CPU, seconds to load). ``JAX_COMPILATION_CACHE_DIR`` set to a
    folder is kept (JAX reads it itself); set to the empty string it keeps the cache off; a
    folder already set in ``jax.config`` is kept. Returns the folder in use, or None (off)."""
    import jax

    if CACHE_ENV in os.environ:
        return os.environ[CACHE_ENV] or None
    if jax.config.jax_compilation_cache_dir:  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
        return jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
    path = default_cache_dir()
    jax.config.update("jax_compilation_cache_dir", str(path))
    return str(path)


def directory() -> Path | None:
    """The folder of exported programs: ``lipmjax-exported/`` inside JAX's compilation cache
    directory while that cache is on; None otherwise (nothing is stored)."""
    import jax

    if not jax.config.jax_enable_compilation_cache:  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
        return None
    root = jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
    return Path(root).expanduser() / FOLDER if root else None


@cache
def source_hash() -> str:
    """sha256 of every file of the lipmjax package (its modules and the model assets: path and
    bytes), once per process."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _versions() -> tuple:
    from importlib import metadata

    out: list[tuple[str, str | None]] = []
    for name in ("jax", "jaxlib", "numpy", "mujoco", "mujoco-mjx"):
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, None))
    return tuple(out)


def avals(leaves) -> tuple:
    """(shape, dtype name) of each array leaf: what a trace depends on besides the tree."""
    import jax
    import numpy as np

    return tuple((tuple(np.shape(x)), str(jax.numpy.result_type(x))) for x in leaves)


def key(name: str, static: Any, args: tuple, devices) -> str:
    """The cache key of program ``name`` with ``static`` arguments over ``args`` on
    ``devices`` (see the module's docstring)."""
    import jax

    leaves, tree = jax.tree_util.tree_flatten(args)
    parts = (name, repr(static), str(tree), avals(leaves), source_hash(), _versions(),
             tuple((d.platform, d.device_kind, d.id) for d in devices), jax.process_count(),
             bool(jax.config.jax_enable_x64), str(jax.config.jax_default_matmul_precision),  # type: ignore[attr-defined]  # (flags are not in jax's stubs)
             sys.version_info[:2])
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:32]


def register(cls: type) -> None:
    """Let ``jax.export`` serialize the pytree dataclass ``cls`` (its static fields pickled):
    called by :func:`lipmjax.core.struct.pytree_dataclass` for every state class."""
    import jax

    try:
        jax.export.register_pytree_node_serialization(
            cls, serialized_name=f"lipmjax:{cls.__module__}.{cls.__qualname__}",
            serialize_auxdata=pickle.dumps, deserialize_auxdata=pickle.loads)
    except ValueError:  # the name is taken: a module reloaded (importlib.reload, autoreload)
        pass  # programs over the new class are then compiled as usual, not stored


def _load(path: Path):
    import jax

    try:
        return jax.export.deserialize(bytearray(path.read_bytes()))
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 - a truncated or foreign file is a miss, and is replaced
        return None


def _store(path: Path, blob: bytes) -> bool:
    """Write ``blob`` to ``path`` atomically; False where the folder is not writable (as JAX's
    own cache, a cache that cannot be written is no error)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(blob)
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        return False
    return True


@dataclasses.dataclass
class Stats:
    """What :func:`compile` did in this process (for the manifest and the tests)."""

    hits: int = 0
    stored: int = 0
    skipped: int = 0

    def since(self, earlier: Stats) -> dict:
        """What happened after ``earlier`` (a copy taken then), as the manifest's
        ``traced_programs``: loaded, stored, not storable (all zero while the compilation
        cache is off)."""
        return {"loaded": self.hits - earlier.hits, "stored": self.stored - earlier.stored,
                "not_storable": self.skipped - earlier.skipped}


STATS = Stats()


def compile(fn, args: tuple, *, name: str, static: Any, devices, in_shardings=None,
            out_shardings=None, storable: bool = True):
    """``fn.lower(*args).compile()`` for the jitted ``fn``, through the exported-program cache
    when it is on. ``static``: every non-array input of the trace (method, ticks, engine ...),
    as a repr-able value; ``devices``: the devices the program runs on. The shardings, if given,
    are those ``fn`` was jitted with. ``storable=False`` (a program known to hold a custom call,
    such as the Triton kernel) compiles the usual way without trying."""
    import jax

    folder = directory() if storable else None
    if folder is None:
        return fn.lower(*args).compile()
    path = folder / f"{name}-{key(name, static, args, devices)}.jaxexport"
    exported = _load(path)
    if exported is None:
        try:
            exported = jax.export.export(fn)(*args)
            blob = exported.serialize()
        except Exception:  # noqa: BLE001 - not serializable: compile as usual, store nothing
            STATS.skipped += 1
            return fn.lower(*args).compile()
        STATS.stored += _store(path, bytes(blob))
    else:
        STATS.hits += 1
    kw = {}
    if in_shardings is not None:
        kw["in_shardings"] = in_shardings
    if out_shardings is not None:
        kw["out_shardings"] = out_shardings
    return jax.jit(exported.call, **kw).lower(*args).compile()


class jit:  # noqa: N801 - used as jax.jit is
    """``jax.jit(fun, static_argnums=...)`` whose traced programs are kept across runs
    (:func:`compile`) while the compilation cache is on: notebooks and the CLI then skip the
    tracing that another process already did. Positional arguments only; the static ones must
    have a stable ``repr`` (methods, names, tick counts, flags). Compiled once per static
    arguments and argument shapes in this process, on the default device."""

    def __init__(self, fun, static_argnums: tuple[int, ...] = ()):
        self.fun, self.static_argnums = fun, tuple(static_argnums)
        self.name = f"{fun.__module__}.{fun.__qualname__}"
        self._compiled: dict = {}

    def __call__(self, *args):
        import jax

        static = tuple(args[i] for i in self.static_argnums)
        dynamic = tuple(a for i, a in enumerate(args) if i not in self.static_argnums)
        leaves, tree = jax.tree_util.tree_flatten(dynamic)
        k = (static, tree, avals(leaves))
        if k not in self._compiled:
            def bound(*dyn):
                it = iter(dyn)
                return self.fun(*(args[i] if i in self.static_argnums else next(it)
                                  for i in range(len(args))))

            self._compiled[k] = compile(jax.jit(bound), dynamic, name=self.name, static=static,
                                        devices=jax.devices()[:1])
        return self._compiled[k](*dynamic)
