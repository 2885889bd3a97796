"""What a stepping method is: the protocol of the foot-reference stage that distinguishes one
method from another (controller steps 7-8 of docs/model.md).

Everything else of a control tick (observe, desired ZMP, saturation, pivot switching, potential,
landing position, the floor) is shared by every method. A method is a :class:`SteppingMethod`:
its name, its swing stage (foot references and tracking for one tick, from a
:class:`SwingInput`), its nominal lift height (for the in-place acceptance), its gains (a
parameter dataclass, the section ``params.<name>`` of :class:`lipmjax.core.params.Params`) and,
optionally, the stability limits of its gains.

The registry of methods lives here too, so that the core can resolve a method by name without
naming any: :func:`register` adds one (a plug-in, a test), and the methods that ship with
lipmjax (``lipmjax.methods.previous``, ``lipmjax.methods.proposed``) are plug-ins like any
other, declared as entry points of the group ``lipmjax.methods`` in ``pyproject.toml`` and
loaded on the first look-up (:func:`names`, :func:`get`, ``Params()``). CONTRIBUTING.md ("How to
add a stepping method") walks through a new one; tests/test_contributing.py runs that walk.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any, Protocol

import jax.numpy as jnp

from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2, Vec3


@pytree_dataclass
class SwingInput(Struct):
    """What the swing stage of a method sees in one tick (after pivot switching).

    Attributes:
      zeta0: () [1/s] eq. (3).
      zmp: Vec2 [m] world, the saturated desired ZMP of eq. (5), held over the tick.
      com_pos, com_vel: Vec2 [m], [m/s] world, the COM state the controller observes.
      phi: () [-] the LIPM potential of eq. (30) with ``zmp`` held.
      reference: Vec2 [m] world, the oscillator's referential COM (d_x, d_y) this tick.
      pivot_xy: Vec2 [m] world, the pivot sole's centre.
      swing_pos, swing_vel: Vec3 [m], [m/s] world, the swing sole (z: height above the floor).
      landing: Vec2 [m] world, the destination of the swing foot (eq. 18 or pedi2's rule).
      side: () [-] +1 if the swing foot is on the pivot's left (+y), -1 on its right.
    """

    zeta0: jnp.ndarray
    zmp: Vec2
    com_pos: Vec2
    com_vel: Vec2
    phi: jnp.ndarray
    reference: Vec2
    pivot_xy: Vec2
    swing_pos: Vec3
    swing_vel: Vec3
    landing: Vec2
    side: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class SteppingMethod:
    """One stepping method (static: hashable, it selects code, not values).

    Attributes:
      name: the name configs, the CLI and result tables use (lower case).
      summary: one line for ``--help`` and docs.
      swing: ``swing(params, s: SwingInput) -> (pos: Vec3, vel: Vec3, phase)``: the swing sole's
        position and velocity at the end of the tick before the floor (the controller applies
        the floor), and the method's phase variable for traces (theta_L of eq. 15 for the
        previous method; 0 where a method has none).
      lift_height: ``lift_height(params) -> h`` [m], the nominal lift (in-place acceptance).
      gains: the method's parameter dataclass (a :func:`~lipmjax.core.struct.pytree_dataclass`
        whose fields are declared with :func:`lipmjax.core.params.real` and friends, so they
        are validated, swept and tuned like any parameter), or None for a method without gains.
        Its instance is the section ``params.<name>`` of every ``Params()``, and its leaves are
        the dotted parameters ``<name>.<field>`` of configs and ``--set``.
      stability_limits: ``stability_limits(params) -> {dotted name: limit}``, host side: for each
        gain that has one, the value at which the discrete loop that gain closes goes unstable
        (the other gains at their values in ``params``); a gain must stay below its limit.
        Tuning keeps candidates inside (``lipmjax.tune``), sensitivity figures draw them. None:
        no limits.
    """

    name: str
    summary: str
    swing: Callable[[Any, SwingInput], tuple[Vec3, Vec3, Any]]
    lift_height: Callable[[Any], Any]
    gains: type | None = None
    stability_limits: Callable[[Any], dict[str, float]] | None = None

    @property
    def params_section(self) -> str | None:
        """The :class:`~lipmjax.core.params.Params` section holding its gains (its name), or None."""
        return self.name if self.gains is not None else None

    def __repr__(self) -> str:
        return f"SteppingMethod({self.name!r})"


def switch(methods, index) -> SteppingMethod:
    """One stepping method that runs ``methods[index]``, with ``index`` a traced integer: several
    methods in one compiled program (a rigid-body rollout compiles for about a minute on a CPU,
    :func:`lipmjax.backends.mjx.rollout_methods`). ``methods``: registered names or SteppingMethods.

    Under ``vmap`` with a batched ``index`` every method's swing stage runs on every row and the
    row's own result is selected (``lax.switch`` becomes a select), so each row gets its own
    method's tick (equal to that method's own rollout up to float rounding of the different
    program: tests/test_methods.py); the stages are cheap next to the physics. The phase variable is cast
    to a common dtype. Not registered (it is built inside a traced function, around a tracer).
    """
    import jax

    chosen = tuple(get(m) for m in methods)

    def swing(params, s: SwingInput):
        branches = [lambda p, s, m=m: _common_phase(m.swing(p, s), s.phi) for m in chosen]
        return jax.lax.switch(index, branches, params, s)

    def lift_height(params):
        return jax.lax.switch(index, [lambda p, m=m: jnp.asarray(m.lift_height(p))
                                      for m in chosen], params)

    return SteppingMethod(name="switch_" + "_".join(m.name for m in chosen),
                          summary="one of " + ", ".join(m.name for m in chosen) + " by a traced index",
                          swing=swing, lift_height=lift_height)


def over_methods(run, params, methods):
    """One program of several methods on one batch: ``run(rows, index)`` on ``len(methods)``
    copies of the batch ``params`` stacked along the row axis (one vmap level: a nested vmap
    of the MJX physics traced 1.6 times as long), ``index`` the method index of each row (an
    int array, for :func:`switch`). The outputs get leading axes (method, row). The batch
    half of ``rollout_methods`` in both backends."""
    import jax

    k = len(methods)
    n = jax.tree_util.tree_leaves(params)[0].shape[0]
    rows = jax.tree_util.tree_map(lambda x: jnp.concatenate([x] * k), params)
    out = run(rows, jnp.repeat(jnp.arange(k), n))
    return jax.tree_util.tree_map(lambda x: x.reshape(k, n, *x.shape[1:]), out)


def _common_phase(out, like):
    pos, vel, phase = out
    return pos, vel, jnp.asarray(phase, like.dtype) * jnp.ones_like(like)


# what the rollouts take as a method: a registered name or the method itself (:func:`get`)
MethodLike = str | SteppingMethod


class Stepping(Protocol):
    """What the controller needs of a stepping method (the static type of a method argument);
    :class:`SteppingMethod` is the implementation every registered method uses."""

    name: str

    def swing(self, params: Any, s: SwingInput) -> tuple[Vec3, Vec3, Any]: ...

    def lift_height(self, params: Any) -> Any: ...


# --- The registry ----------------------------------------------------------------------------

# the entry-point group of stepping methods (pyproject.toml): name = "module:ATTRIBUTE"
ENTRY_POINT_GROUP = "lipmjax.methods"

_REGISTRY: dict[str, SteppingMethod] = {}
_loaded = False
_generation = 0  # counts the changes of the registry (caches of Params() key on it)


def generation() -> int:
    """A number that changes whenever a method is registered or removed: what a cache of
    ``Params()`` (whose gain sections follow the registry) must include in its key."""
    return _generation


def _load_entry_points() -> None:
    """Register every method declared as an entry point of :data:`ENTRY_POINT_GROUP` (once;
    built-ins first: they are lipmjax's own entry points)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    from importlib.metadata import entry_points

    found = sorted(entry_points(group=ENTRY_POINT_GROUP),
                   key=lambda ep: (not ep.value.startswith("lipmjax."), ep.value))
    if not found:
        raise RuntimeError(
            f"no stepping method is declared (entry-point group {ENTRY_POINT_GROUP!r}): lipmjax "
            "is not installed, or its metadata is stale; install it with `pip install -e .` "
            "from the repository")
    for ep in found:
        method = ep.load()
        if method.name != ep.name:
            raise RuntimeError(f"entry point {ep.name} = {ep.value!r} of group "
                               f"{ENTRY_POINT_GROUP!r} loads the method named {method.name!r}")
        _REGISTRY.setdefault(method.name, method)


def register(method: SteppingMethod, replace: bool = False) -> SteppingMethod:
    """Add ``method`` to the registry (its name a lower-case identifier); returns it. A name
    that is taken is an error unless ``replace``. ``Params()`` made afterwards hold the
    method's gains as the section ``params.<name>``."""
    _load_entry_points()
    if method.name != method.name.lower() or not method.name.isidentifier():
        raise ValueError(f"method name {method.name!r}: must be a lower-case identifier")
    if method.gains is not None and not dataclasses.is_dataclass(method.gains):
        raise ValueError(f"method {method.name!r}: gains must be a pytree dataclass, "
                         f"not {method.gains!r}")
    if method.name in _REGISTRY and not replace and _REGISTRY[method.name] is not method:
        raise ValueError(f"a stepping method named {method.name!r} is already registered")
    global _generation
    _REGISTRY[method.name] = method
    _generation += 1
    return method


def unregister(name: str) -> None:
    """Remove a registered method (built-ins included; for tests and plug-ins)."""
    global _generation
    _load_entry_points()
    if _REGISTRY.pop(name.lower(), None) is not None:
        _generation += 1


def names() -> tuple[str, ...]:
    """The registered method names, built-ins first."""
    _load_entry_points()
    return tuple(_REGISTRY)


def registered() -> tuple[SteppingMethod, ...]:
    """The registered methods, built-ins first."""
    _load_entry_points()
    return tuple(_REGISTRY.values())


def get(method: str | SteppingMethod) -> SteppingMethod:
    """The method of that name (case-insensitive), or ``method`` itself if it is one."""
    if isinstance(method, SteppingMethod):
        return method
    _load_entry_points()
    try:
        return _REGISTRY[str(method).lower()]
    except KeyError:
        raise ValueError(f"unknown stepping method {method!r}; registered: "
                         f"{', '.join(names())}") from None


def default_gains() -> dict[str, Any]:
    """Each registered method's default gains, by method name (methods without gains left out):
    the gain sections of ``Params()``."""
    return {m.name: m.gains() for m in registered() if m.gains is not None}


def stability_limits(methods, params: Any) -> dict[str, float]:
    """The stability limits (dotted name -> limit) of the gains of ``methods`` at ``params``
    (host side; methods without limits contribute none)."""
    out: dict[str, float] = {}
    for m in methods:
        limits = get(m).stability_limits
        if limits is not None:
            out.update(limits(params))
    return out


class _Methods:
    """The registry as a namespace: ``Method.PREVIOUS``, ``Method["previous"]``, iteration."""

    def __getattr__(self, name: str) -> SteppingMethod:
        if name.startswith("__"):
            raise AttributeError(name)
        try:
            return get(name)
        except ValueError as err:
            raise AttributeError(str(err)) from None

    def __getitem__(self, name: str) -> SteppingMethod:
        return get(name)

    def __iter__(self) -> Iterator[SteppingMethod]:
        return iter(registered())

    def __repr__(self) -> str:
        return f"<stepping methods: {', '.join(names())}>"


Method = _Methods()
