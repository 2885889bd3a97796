"""The backend registry: every simulation backend behind one signature (as Brax's pipelines).

A backend is a module with the point-mass backend's functions (:mod:`lipmjax.backends.point_mass`):

  ``init(params) -> state``
  ``step(params, state, method, record=False) -> (state, trace or None)``
  ``rollout(params, method, n_steps, record=False) -> (state, outcome, trace or None)``
  ``finish(params, state) -> (state, outcome)``, the end of a rollout (sets ``regained``)

each with its own parameters as an optional last argument (``mparams`` of the MJX backend),
all returning the same :class:`~lipmjax.core.outcome.Outcome` (:data:`OUTCOME_FIELDS`). ``method``,
``n_steps`` and ``record`` are static; the rest is traced (CONTRIBUTING.md). A
:class:`Backend` is that module's name plus what the sweep runner needs to know without
importing it (chunk sizing, engines); the module is imported on first use of a function, so
the point-mass backend never imports MuJoCo.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from types import ModuleType
from typing import Any, Protocol

from lipmjax.core.outcome import Outcome
from lipmjax.core.params import Params
from lipmjax.core.stepping import MethodLike
from lipmjax.runtime.xla_flags import avoid_mjx_cpu_deadlock

__all__ = ["BACKENDS", "OUTCOME_FIELDS", "Backend", "BackendModule", "get", "names", "register"]

# The outcome schema every backend's rollout / finish returns (lipmjax/core/outcome.py).
OUTCOME_FIELDS = tuple(f.name for f in dataclasses.fields(Outcome))


class BackendModule(Protocol):
    """What a backend's module provides (the point mass, :mod:`lipmjax.backends.point_mass`, and
    the rigid body, :mod:`lipmjax.backends.mjx`): one signature, as MJX's ``step(m, d) -> d``.
    A backend's own parameters (``mparams`` of the rigid body) are an optional last argument
    of each; ``method``, ``n_steps`` and ``record`` are static."""

    def init(self, params: Params, /, *own: Any) -> Any: ...

    def step(self, params: Params, state: Any, method: MethodLike, record: bool = False,
             /, *own: Any) -> tuple[Any, Any]: ...

    def rollout(self, params: Params, method: MethodLike, n_steps: int, record: bool = False,
                /, *own: Any) -> tuple[Any, Outcome, Any]: ...

    def finish(self, params: Params, state: Any, /, *own: Any) -> tuple[Any, Outcome]: ...


@dataclasses.dataclass(frozen=True)
class Backend:
    """One registered backend.

    Attributes:
      name: the registry key (``sweep.backend`` in a sweep config).
      module: dotted name of the module holding ``init`` / ``step`` / ``rollout`` / ``finish``
        (imported lazily, on first use of one of them).
      bytes_per_scenario: [B] device memory per in-flight scenario (scan carry, vmapped
        temporaries, outputs) with a wide margin: the chunk-size estimate on accelerators.
      cpu_chunk_size: scenarios per CPU device per chunk.
      engines: the sweep engines it runs on (``"triton"``: the one-kernel point-mass engine,
        :mod:`lipmjax.backends.kernel`).
      batched: the module has ``batched_rollout(params, in_axes, method, n_steps, engine,
        block=...)`` and ``default_block(engine, platform)`` (engines, cache-sized blocks; the
        runner calls it per device inside ``shard_map``); False: the runner batches
        ``rollout`` with a plain ``jax.vmap``.
      outcome: the outcome type ``rollout`` and ``finish`` return (fields
        :data:`OUTCOME_FIELDS`).
      one_program: the sweep runs every method through one compiled chunk function, the method
        a traced index (:func:`lipmjax.core.stepping.switch`): for a backend whose physics compiles
        for far longer than the methods' stages run (the rigid body: a minute or more per
        program on a CPU), one compilation instead of one per method.
      label: what the backend models, in words (map titles, reports).
      fidelity: orders backends for ``lipmjax gap`` (the model gap of a cheaper model against a
        more faithful one: the lower fidelity first).
      limits: it models the robot's joint and actuator limits, switched on by ``sweep.limits``
        (its module's ``sweep_params(sweep)`` returns its own parameters for the rollout's last
        argument, or None for its defaults).
      push_estimate: its controller can estimate the external force from its sensors,
        switched on by ``sweep.push_estimate`` (through the same ``sweep_params``).
      setup: called by the command line before JAX starts, for XLA flags the backend needs
        (e.g. :func:`lipmjax.runtime.xla_flags.avoid_mjx_cpu_deadlock`), or None.
      persistent_cache: its sweeps use the persistent compilation cache by default (programs
        that compile for minutes; docs/sweeps.md).
      ignores: the :class:`~lipmjax.core.params.Params` sections it does not model (the rigid
        body has real servos, an observer and a push point, so the point mass's optional
        ``plant`` terms mean nothing there): a sweep that sets a leaf of one is refused.
    """

    name: str
    module: str
    bytes_per_scenario: int
    cpu_chunk_size: int
    engines: tuple[str, ...] = ("xla",)
    batched: bool = False
    outcome: type = Outcome
    one_program: bool = False
    label: str = ""
    fidelity: int = 0
    limits: bool = False
    push_estimate: bool = False
    setup: Callable[[], object] | None = None
    persistent_cache: bool = False
    ignores: tuple[str, ...] = ()

    def load(self) -> ModuleType:
        """The backend's module (imported on the first call): a :class:`BackendModule`."""
        return importlib.import_module(self.module)

    @property
    def init(self) -> Callable:
        return self.load().init

    @property
    def step(self) -> Callable:
        return self.load().step

    @property
    def rollout(self) -> Callable:
        return self.load().rollout

    @property
    def finish(self) -> Callable:
        return self.load().finish

    def sweep_params(self, sweep) -> Any:
        """The backend's own parameters for a sweep section (``sweep.limits``,
        ``sweep.push_estimate``), passed as the rollout's last argument; None: the rollout's
        defaults."""
        return self.load().sweep_params(sweep) if self.limits or self.push_estimate else None

    @property
    def batched_rollout(self) -> Callable | None:
        """``batched_rollout`` of the module where it has one (:attr:`batched`), else None."""
        return self.load().batched_rollout if self.batched else None


BACKENDS: dict[str, Backend] = {
    # The paper's point-mass LIPM. Memory: the rollout peaked at about 150 B per scenario on an
    # H100 (592 MB at 4e6, BENCHMARKS.md). CPU chunks: larger ones gain nothing there and make
    # progress and resume coarser.
    "point_mass": Backend(name="point_mass", module="lipmjax.backends.point_mass",
                          bytes_per_scenario=4096, cpu_chunk_size=16384,
                          engines=("xla", "triton"), batched=True, label="point-mass model"),
    # The rigid body in MuJoCo MJX (docs/mjx.md): a scenario carries the whole mjx.Data
    # (contacts, constraint rows), far more. CPU chunks below the batch of 384 at which JAX 0.10
    # can deadlock.
    "mjx": Backend(name="mjx", module="lipmjax.backends.mjx", bytes_per_scenario=256 * 1024,
                   cpu_chunk_size=256, one_program=True, label="rigid-body model (MJX)",
                   fidelity=1, limits=True, push_estimate=True, setup=avoid_mjx_cpu_deadlock, persistent_cache=True,
                   ignores=("plant",)),
}


def register(backend: Backend, replace: bool = False) -> Backend:
    """Add a backend (a plug-in, a test): its module is imported on first use; a taken name is
    an error unless ``replace``."""
    if backend.name in BACKENDS and not replace and BACKENDS[backend.name] is not backend:
        raise ValueError(f"a backend named {backend.name!r} is already registered")
    BACKENDS[backend.name] = backend
    return backend


def names() -> tuple[str, ...]:
    """The registered backend names."""
    return tuple(BACKENDS)


def get(name: str) -> Backend:
    """The backend registered as ``name``; a ValueError naming the allowed names otherwise."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise ValueError(f"unknown backend {name!r}; allowed: "
                         f"{', '.join(repr(n) for n in BACKENDS)}") from None
