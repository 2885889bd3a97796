"""The compiled chunk program of a sweep: which devices, which engine, how a chunk's rows become
parameter leaves on the device (:class:`GridDecoder`: the grid decoded from a start index and a
count) and the sharded, vmapped rollout of one chunk (:func:`make_chunk_fn`, :class:`ChunkRunner`)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from lipmjax import backends
from lipmjax.core import push as push_lib
from lipmjax.core import stepping
from lipmjax.core.params import as_arrays, encode, field_meta, iter_leaves, set_by_name
from lipmjax.io import cells
from lipmjax.io.results import TableOutcome
from lipmjax.methods import Method
from lipmjax.runtime import export_cache
from lipmjax.scenarios import axes as axes_table
from lipmjax.scenarios.config import ConfigError, SweepConfig
from lipmjax.sweep import chunks
from lipmjax.sweep.chunks import LazyGrid, jitter_dtype


@dataclass(frozen=True)
class DevicePlan:
    """Where and in what chunks a sweep runs."""

    devices: tuple
    chunk_size: int
    process_index: int = 0
    process_count: int = 1
    engine: str = "xla"  # the resolved sweep.engine: "xla" or "triton"


def plan_devices(cfg: SweepConfig, device_ids: list[int] | None, n_rows: int) -> DevicePlan:
    """Pick the local devices and a chunk size that fits their memory."""
    import jax

    local = jax.local_devices()
    if device_ids:
        bad = [i for i in device_ids if i < 0 or i >= len(local)]
        if bad:
            raise ConfigError(f"--devices {bad}: only local devices 0..{len(local) - 1} exist "
                              f"({local[0].platform})")
        devices = tuple(local[i] for i in device_ids)
    else:
        devices = tuple(local)
    n_dev = len(devices)
    if cfg.sweep.chunk_size:
        chunk = cfg.sweep.chunk_size
    else:
        chunk = auto_chunk_size(devices[0], cfg.sweep.backend) * n_dev
    per_proc = math.ceil(n_rows / max(jax.process_count(), 1))
    chunk = min(chunk, max(per_proc, 1))
    chunk = int(math.ceil(chunk / n_dev) * n_dev)  # a multiple of the device count
    return DevicePlan(devices, chunk, jax.process_index(), jax.process_count(),
                      resolve_engine(cfg, devices))


def resolve_engine(cfg: SweepConfig, devices) -> str:
    """``sweep.engine`` for these devices: ``auto`` is triton on CUDA GPUs (point-mass backend,
    float32), xla otherwise; ``triton`` anywhere but on CUDA GPUs is an error (before any
    work)."""
    cuda = all(d.platform in ("gpu", "cuda")
               and "rocm" not in str(getattr(d.client, "platform_version", "")).lower()
               for d in devices)
    engine = cfg.sweep.engine
    if engine == "auto":
        kernel_ok = "triton" in backends.get(cfg.sweep.backend).engines and not cfg.sweep.x64
        return "triton" if cuda and kernel_ok else "xla"
    if engine == "triton" and not cuda:
        raise ConfigError(f"sweep.engine = 'triton': runs on CUDA GPUs only, and this run's "
                          f"devices are {devices[0].platform} ({devices[0].device_kind}); use "
                          "'auto' or 'xla'")
    return engine


def auto_chunk_size(device, backend: str = "point_mass") -> int:
    """Scenarios per device per chunk: a quarter of the device memory on accelerators (at the
    backend's ``bytes_per_scenario``), the backend's ``cpu_chunk_size`` on CPU
    (:mod:`lipmjax.backends`)."""
    spec = backends.get(backend)
    if device.platform == "cpu":
        return spec.cpu_chunk_size
    try:
        limit = device.memory_stats()["bytes_limit"]
    except Exception:  # noqa: BLE001 - a backend without memory stats
        limit = 8 << 30
    per = spec.bytes_per_scenario
    return int(2 ** math.floor(math.log2(max(limit // 4 // per, 1024))))


def swept_leaf_columns(df: pd.DataFrame, cfg: SweepConfig) -> dict[str, np.ndarray]:
    """The swept parameter leaves of the scenario rows ``df`` (a chunk of the scenario table
    with resolved onsets), by dotted parameter name (numpy, float64 / bool): the push, the
    jittered initial COM and every parameter axis of ``cfg``. Feed to :func:`batched_params`."""
    base = cfg.base_params()
    # the jitter is added in the sweep's dtype, as the device's grid adds it
    # (lipmjax.sweep.chunks.decode_rows); without jitter these are the nominal values
    dt = jitter_dtype(cfg)
    com0 = np.asarray(base.initial.com_pos, dt)
    onset = (df["onset"].to_numpy(dt) + df["jitter_onset"].to_numpy(dt) if "jitter_onset" in df
             else df["onset_applied"].to_numpy(dt))
    # the push leaves from the push axes' rows (lipmjax.scenarios.axes): the grid completed the
    # magnitude from the strength axis (lipmjax.scenarios.grid.push_columns) and the onsets
    # per method (resolve_onsets), so the rows' columns here are magnitude, duration and
    # direction; the onset is the resolved one with its jitter
    push = axes_table.leaves_of(axes_table.LeafContext(base), {
        n: df[n].to_numpy() for n in ("magnitude", "duration", "direction")})
    cols = {
        "push.magnitude": push["push.magnitude"].astype(np.float64),
        "push.duration": push["push.duration"].astype(np.float64),
        "push.onset": onset.astype(np.float64),
        "push.direction": push["push.direction"],
        "push.toward_swing": push["push.toward_swing"],
        "initial.com_pos": (com0 + df[["jitter_com_x", "jitter_com_y"]].to_numpy(dt)
                            ).astype(np.float64),
    }
    return cols | param_leaves(cfg, df)


def batched_params(cfg: SweepConfig, leaves: dict[str, np.ndarray], dtype):
    """(params, in_axes): the base params with the swept leaves batched on axis 0."""
    import jax

    params = cfg.base_params()
    for name, value in leaves.items():
        params = set_by_name(params, name, value)
    params = as_arrays(params, dtype)
    axes = [0 if name in leaves else None for name, _ in iter_leaves(params)]
    return params, jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), axes)


def backend_rollout(backend: str) -> Callable:
    """The backend's ``rollout`` (:func:`lipmjax.backends.get`; imported on first use)."""
    return backends.get(backend).rollout


def rollout_extra(cfg: SweepConfig, record: bool = False) -> tuple:
    """The arguments of the backend's ``rollout`` after (params, method, n_steps): ``record``
    and, where the backend has its own parameters for this sweep (``sweep.limits``,
    ``sweep.push_estimate``: :meth:`lipmjax.backends.Backend.sweep_params`), those. The sweep's
    chunks and every replay of one of its rows (a recorded rollout drawn or sent to the
    explorer) pass the same ones, so that they run the same robot."""
    own = backends.get(cfg.sweep.backend).sweep_params(cfg.sweep)
    return (record,) if own is None else (record, as_arrays(own))


def one_row(params, in_axes, at: int):
    """Row ``at`` of the batched ``params`` (:func:`batched_params`): every leaf batched in
    ``in_axes`` indexed, the shared ones as they are: one scenario's Params for a plain
    rollout."""
    import jax

    leaves, tree = jax.tree_util.tree_flatten(params)
    axes = jax.tree_util.tree_leaves(in_axes, is_leaf=lambda x: x is None)
    return jax.tree_util.tree_unflatten(tree, [leaf if ax is None else leaf[at]
                                               for leaf, ax in zip(leaves, axes)])


def row_sharding(devices):
    """The scenario axis split over ``devices`` (a 1-D mesh named ``scenarios``)."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    return NamedSharding(Mesh(np.array(devices), ("scenarios",)), PartitionSpec("scenarios"))


def make_chunk_fn(cfg: SweepConfig, method_name: str, n_steps: int, in_axes, plan: DevicePlan):
    """jit(vmap(rollout)) over one chunk, the scenario axis sharded over the plan's devices.

    Returns (fn, shardings) where fn(params) -> (:class:`~lipmjax.io.results.TableOutcome`,
    delivered impulse), batched: only what the tables read; for a backend with
    ``one_program`` fn(params, index) runs method ``cfg.sweep.methods[index]`` (a traced
    scalar: one program for every method, :func:`lipmjax.core.stepping.switch`; unbatched, so each
    chunk runs one method's branch only) and ``method_name`` is not used.
    """
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    spec = backends.get(cfg.sweep.backend)
    rollout = spec.rollout

    def impulse(params):
        return push_lib.delivered_impulse(params.push, n_steps * params.dt)

    extra = rollout_extra(cfg)  # with the backend's own parameters (sweep.limits, ...), if any

    def one(params, index=None):
        method = (Method[method_name.upper()] if index is None
                  else stepping.switch(tuple(cfg.sweep.methods), index))
        _, out, _ = rollout(params, method, n_steps, *extra)
        return TableOutcome.of(out), impulse(params)

    batched = row_sharding(plan.devices)
    mesh = batched.mesh
    replicated = NamedSharding(mesh, PartitionSpec())
    shardings = jax.tree_util.tree_map(lambda a: replicated if a is None else batched, in_axes,
                                       is_leaf=lambda x: x is None)
    if spec.one_program:
        per_method = jax.vmap(one, in_axes=(in_axes, None))
        return (jax.jit(per_method, in_shardings=(shardings, replicated), out_shardings=batched),
                shardings)
    fn: Callable
    if not spec.batched:
        fn = jax.vmap(one, in_axes=(in_axes,))
    else:
        batched_rollout = spec.batched_rollout
        block = spec.load().default_block(plan.engine, plan.devices[0].platform)

        def local_chunk(params):
            # each device runs its shard of the chunk: one kernel (triton) or a lax.map over
            # cache-sized blocks (xla on CPU; one vmap on GPUs)
            # on CPU the unpushed ticks that the chunk's scenarios share run once
            _, out = batched_rollout(params, in_axes, Method[method_name.upper()], n_steps,
                                     plan.engine, block=block, final_state=False,
                                     share_prefix=plan.devices[0].platform == "cpu")
            return TableOutcome.of(out), jax.vmap(impulse, in_axes=(in_axes,))(params)

        specs = jax.tree_util.tree_map(lambda s: s.spec, shardings)
        fn = jax.shard_map(local_chunk, mesh=mesh, in_specs=(specs,),
                           out_specs=PartitionSpec("scenarios"), check_vma=False)
    fn = jax.jit(fn, in_shardings=(shardings,), out_shardings=batched)
    return fn, shardings


# Compiled one-program chunk functions (backends with ``one_program``), shared by the
# ChunkRunners of every method: the key holds all that the program depends on
_ONE_PROGRAM: dict = {}


class ChunkRunner:
    """The compiled chunk function of one method (:func:`compile_chunk_fn`), compiled on first
    use and shared by the rows stage and boundary mode; and the jitted cell reduction. For a
    backend with ``one_program`` the compiled function is shared by every method's runner
    (the method its traced index): the first method compiles it, the others find it."""

    def __init__(self, cfg, method, n_steps, plan, info, progress=None):
        self.cfg, self.method, self.n_steps, self.plan = cfg, method, n_steps, plan
        self.info, self.progress = info, progress
        self.compiled = self.shardings = None
        self._reduce = None

    def __call__(self, params, in_axes):
        """(outcome, delivered impulse) of one chunk's params, on the devices."""
        import jax

        one_program = backends.get(self.cfg.sweep.backend).one_program
        if self.compiled is None:
            key = (self.cfg.sweep.backend, tuple(self.cfg.sweep.methods),
                   self.cfg.sweep.backend_switches,
                   self.n_steps, repr(in_axes), self.plan.engine, tuple(d.id for d in self.plan.devices),
                   export_cache.avals(jax.tree_util.tree_leaves(params)),
                   str(jax.tree_util.tree_structure(params)))
            if one_program and key in _ONE_PROGRAM:
                self.compiled, self.shardings, self.info["engine"] = _ONE_PROGRAM[key]
            else:
                if self.progress:
                    self.progress.stage(f"compiling {self.method}")
                t0 = time.perf_counter()
                self.compiled, self.shardings, self.info["engine"] = compile_chunk_fn(
                    self.cfg, self.method, self.n_steps, in_axes, self.plan, params, self.info)
                self.info["compile_s"] = (self.info.get("compile_s", 0.0)
                                          + time.perf_counter() - t0)
                if one_program:
                    _ONE_PROGRAM[key] = (self.compiled, self.shardings, self.info["engine"])
            if self.progress:
                self.progress.stage(f"running {self.method}")
        params = jax.device_put(params, self.shardings)
        if one_program:
            return self.compiled(params, np.int32(self.cfg.sweep.methods.index(self.method)))
        return self.compiled(params)

    def reduce(self, out, impulse, start: int, stop: int):
        """Per-cell (counts, sums) of the chunk of rows ``[start, stop)`` (padded to the
        chunk size) on the devices (:func:`lipmjax.io.cells.reduce_cells`; the chunk-local
        cell index and the padding mask made there from the range): device arrays, not yet
        copied to the host."""
        import jax
        import jax.numpy as jnp
        from jax.sharding import NamedSharding, PartitionSpec

        if self._reduce is None:
            chunk, reps = self.plan.chunk_size, self.cfg.sweep.replicas
            k = cells.local_cells(chunk, reps)
            row = row_sharding(self.plan.devices)

            def reduce(o, i, a, b):
                r = a + jnp.arange(chunk, dtype=jnp.int32)
                r = jax.lax.with_sharding_constraint(r, row)
                return cells.reduce_cells(o, i, r // reps - a // reps, r < b, k)

            self._reduce = jax.jit(reduce, out_shardings=NamedSharding(row.mesh, PartitionSpec()))
        return self._reduce(out, impulse, np.int32(start), np.int32(stop))


class GridDecoder:
    """A method's chunks decoded on the devices from their row range (``[sweep] table`` both
    modes): the grid's value tables (:func:`lipmjax.sweep.chunks.grid_tables`) and the base
    parameters are converted and put on the devices once; each call runs one small program
    that decodes rows ``start .. start + chunk - 1`` (the padding repeats row ``stop - 1``,
    as the host's padding did) into the swept leaves, sharded as the chunk function takes
    them. Returns (params, count of rows whose jittered push leaves [0, horizon)); the host
    builds nothing per row. ``in_axes``: the batch axes, as :func:`batched_params`'."""

    def __init__(self, cfg: SweepConfig, grid: LazyGrid, ref: dict, dtype, plan: DevicePlan):
        import jax
        import jax.numpy as jnp
        from jax.sharding import NamedSharding, PartitionSpec

        if grid.n_rows >= 2 ** 31:
            raise ConfigError(f"{grid.n_rows} scenarios per method: at most 2^31 - 1 (row "
                              "indices are int32 on the devices); split the sweep")
        tables = chunks.grid_tables(grid, ref["cycle_start"], ref["period"])
        base = as_arrays(cfg.base_params(), dtype)
        names = [name for name, _ in iter_leaves(base)]
        leaves, self.treedef = jax.tree_util.tree_flatten(base)
        batched = set(tables.leaves)
        self.in_axes = jax.tree_util.tree_unflatten(
            self.treedef, [0 if n in batched else None for n in names])
        row = row_sharding(plan.devices)
        replicated = NamedSharding(row.mesh, PartitionSpec())
        self.names = names
        self.fixed = [None if n in batched else jax.device_put(v, replicated)
                      for n, v in zip(names, leaves)]
        np_dtype = np.dtype(dtype).type
        self.cast = jax.device_put(chunks.cast_tables(tables, np_dtype), replicated)
        chunk = plan.chunk_size

        def decode(start, stop, cast):
            r = jnp.minimum(start + jnp.arange(chunk, dtype=jnp.int32), stop - 1)
            r = jax.lax.with_sharding_constraint(r, row)
            return chunks.decode_rows(tables, cast, r, jnp, np_dtype)

        self._decode = jax.jit(decode, out_shardings=({n: row for n in tables.leaves},
                                                      replicated))

    def __call__(self, start: int, stop: int):
        import jax

        leaves, bad = self._decode(np.int32(start), np.int32(stop), self.cast)
        full = [leaves[n] if f is None else f for n, f in zip(self.names, self.fixed)]
        return jax.tree_util.tree_unflatten(self.treedef, full), bad


def param_leaves(cfg: SweepConfig, df: pd.DataFrame) -> dict[str, np.ndarray]:
    """The swept parameter leaves of rows of the grid, by dotted name (choices as codes)."""

    cols = {}
    for name in cfg.param_axes():
        kind = field_meta(name)["kind"]
        values = df[name].to_numpy()
        cols[name] = (encode(name, values) if kind == "choice"
                      else values.astype(bool if kind == "flag" else np.float64))
    return cols


def compile_chunk_fn(cfg, method, n_steps, in_axes, plan, params, info):
    """Compile the chunk function of :func:`make_chunk_fn` for the batched ``params`` (and their
    ``in_axes``) of ``method`` over ``n_steps`` ticks on ``plan``'s devices; returns (compiled,
    shardings, engine). With ``engine = "auto"`` a kernel engine that fails to compile (a GPU or
    jaxlib whose Triton cannot build it) falls back to xla, with a warning on stderr and the
    reason in ``info["engine_fallback"]`` (the manifest's timing)."""
    def compiled(plan):
        fn, shardings = make_chunk_fn(cfg, method, n_steps, in_axes, plan)
        if backends.get(cfg.sweep.backend).one_program:  # every method, its index an argument
            from jax.sharding import NamedSharding, PartitionSpec

            static = (cfg.sweep.backend, tuple(cfg.sweep.methods), cfg.sweep.backend_switches,
                      n_steps,
                      plan.engine, repr(in_axes))
            index = NamedSharding(row_sharding(plan.devices).mesh, PartitionSpec())
            return export_cache.compile(fn, (params, np.int32(0)), name="chunk", static=static,
                                        devices=plan.devices, in_shardings=(shardings, index),
                                        out_shardings=row_sharding(plan.devices),
                                        storable=plan.engine == "xla"), shardings
        static = (cfg.sweep.backend, method, n_steps, plan.engine, repr(in_axes))
        return export_cache.compile(fn, (params,), name="chunk", static=static,
                                    devices=plan.devices, in_shardings=(shardings,),
                                    out_shardings=row_sharding(plan.devices),
                                    storable=plan.engine == "xla"), shardings

    try:
        return (*compiled(plan), plan.engine)
    except Exception as err:  # noqa: BLE001 - any compiler failure; re-raised unless auto
        if not (plan.engine == "triton" and cfg.sweep.engine == "auto"):
            raise
        reason = f"{type(err).__name__}: {str(err).strip().splitlines()[0][:300]}"
        print(f"lipmjax: warning: method {method}: the triton engine did not compile "
              f"({reason}); running the xla engine", file=sys.stderr)
        info["engine_fallback"] = reason
    import dataclasses

    return (*compiled(dataclasses.replace(plan, engine="xla")), "xla")

