"""The point-mass backend: ``init`` / ``step`` / ``rollout`` of the biped on the LIPM.

The paper's own simulation model: all mass at the COM, the real ZMP equal to the saturated
desired ZMP, held over each control period, the feet where the controller puts them (unless the
optional plant terms of ``params.plant`` are set: :mod:`lipmjax.core.plant`). A tick
is the controller (:func:`lipmjax.core.controller.control`: observe -> desired ZMP -> saturate
-> potential/phase -> foot references -> foot tracking) followed by the push, the exact
integration of eqs. (1)-(2) and the outcome stage.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lipmjax.backends import kernel
from lipmjax.core import dynamics, oscillator, plant, push, stepping, support, vec
from lipmjax.core import outcome as outcome_lib
from lipmjax.core.controller import Command, Feet, Method, Stance, control_stance, nominal_stance
from lipmjax.core.outcome import Outcome
from lipmjax.core.params import Params
from lipmjax.core.stepping import MethodLike
from lipmjax.core.struct import Struct, pytree_dataclass
from lipmjax.core.vec import Vec2

__all__ = ["ENGINES", "XLA_CPU_BLOCK", "Command", "Feet", "Method", "Prefix", "Stance", "State",
           "Trace", "batched_rollout", "default_block", "finish", "init", "map_blocks", "rollout",
           "rollout_batch", "rollout_methods", "shared_prefix", "step"]


@pytree_dataclass
class State(Struct):
    """Point-mass biped state between control ticks: one scalar leaf per component (under
    ``vmap`` every leaf is a (batch,) array, so a tick fuses into few loops:
    docs/performance.md).

    Attributes:
      com_pos: Vec2 [m] world, COM (x, y).
      com_vel: Vec2 [m/s] world, COM velocity.
      stance: the :class:`~lipmjax.core.controller.Stance` (pivot sole, swing sole position and
        velocity).
      push_dir: Vec2 [-] world, unit direction of the push (fixed at its onset).
      tick: () int32, number of ticks done; time is tick * dt (no float accumulation).
      outcome: the :class:`~lipmjax.core.outcome.Outcome` accumulated so far.
      plant: the :class:`~lipmjax.core.plant.PlantState` of the optional plant terms
        (``params.plant``), None without them (the paper's model).
    """

    com_pos: Vec2
    com_vel: Vec2
    stance: Stance
    push_dir: Vec2
    tick: jnp.ndarray
    outcome: Outcome
    plant: plant.PlantState | None = None

    @property
    def feet(self) -> Feet:
        """The stance as (left, right) arrays."""
        return self.stance.feet()


@pytree_dataclass
class Trace(Struct):
    """Per-tick record of a rollout (``record=True``); the leading axis is time.

    Attributes:
      t: () [s] time at the start of the tick.
      com_pos, com_vel: Vec2 [m], [m/s] world, at the start of the tick.
      foot_pos: (2, 3) [m] world, feet (left, right) at the start of the tick.
      command: the controller's :class:`~lipmjax.core.controller.Command` of the tick (ICP,
        desired and applied ZMP, Phi, theta_L, support region, touchdown).
      pivot: () int32, pivot foot during the tick.
      force: Vec2 [N] world, push force during the tick.
      fell: () bool, fallen by the end of the tick.
    """

    t: jnp.ndarray
    com_pos: Vec2
    com_vel: Vec2
    foot_pos: jnp.ndarray
    command: Command
    pivot: jnp.ndarray
    force: Vec2
    fell: jnp.ndarray


def init(params: Params) -> State:
    """Feet grounded at their nominal positions, COM at ``params.initial``."""
    com_pos = Vec2.of(params.initial.com_pos)
    dtype = com_pos.x.dtype
    com_vel = Vec2.of(params.initial.com_vel).astype(dtype)
    return State(
        com_pos=com_pos,
        com_vel=com_vel,
        stance=nominal_stance(params, dtype),
        push_dir=push.fixed_direction(params.push).astype(dtype),
        tick=jnp.array(0, jnp.int32),
        outcome=outcome_lib.init_outcome(dtype),
        plant=None if params.plant is None else plant.init(com_pos, com_vel),
    )


def step(params: Params, state: State, method: MethodLike, record: bool = False):
    """One control tick: observe -> controller -> realised ZMP -> push -> exact LIPM step ->
    outcome. The plant terms (``params.plant``, :mod:`lipmjax.core.plant`) are off by default:
    the controller then sees the true COM state and the plant realises its ZMP at once.

    Returns (State, Trace or None); the trace (``record``) is built only when asked for.
    """
    robot, dt = params.robot, params.dt
    zeta0 = dynamics.zeta(robot.g, robot.z0)
    tick = state.tick.astype(jnp.result_type(dt))

    # observe: the true COM state, or the observer's (the optional plant terms are a static
    # choice: without them the program is the paper's model, unchanged)
    terms, pstate = params.plant, state.plant
    obs_pos, obs_vel = state.com_pos, state.com_vel
    if terms is not None and pstate is not None:
        obs_pos, obs_vel = plant.observe(terms, dt, pstate, state.com_pos, state.com_vel)
    stance, cmd = control_stance(params, method, obs_pos, obs_vel, state.stance)
    zmp = cmd.zmp
    if terms is not None and pstate is not None:
        # the realised ZMP; the observer's prediction of the next tick
        # the swing leg's reaction (its sole's acceleration over this tick, lagged)
        swing_acc, shift = plant.swing_shift(terms, dt, pstate.swing_acc,
                                             state.stance.swing_vel.xy, stance.swing_vel.xy,
                                             zeta0)
        zmp = plant.realised_zmp(terms, dt, pstate.zmp, cmd.zmp, cmd.region,
                                 state.com_pos - obs_pos, state.com_vel - obs_vel, zeta0, shift)
        pstate = plant.predict(obs_pos, obs_vel, cmd.zmp, zmp, swing_acc, robot.mass, zeta0, dt)

    # push (its direction rule sees the soles at the tick's start, labelled by this tick's
    # pivot), then the exact integration of eqs. (1)-(2) with the ZMP and force held
    old = state.stance
    old_left = old.pivot == support.LEFT
    push_dir, f = push.tick_push(params.push, state.push_dir, stance.pivot == support.LEFT,
                                 vec.where(old_left, old.pivot_xy, old.swing_pos.xy),
                                 vec.where(old_left, old.swing_pos.xy, old.pivot_xy), tick, dt)
    felt = f if terms is None else plant.push_lever(terms, f, robot.z0)  # pushed above the COM
    com_pos, com_vel = vec.materialize(
        dynamics.lipm_step(state.com_pos, state.com_vel, zmp, felt, robot.mass, zeta0, dt))

    # outcome
    swing_grounded = support.grounded(stance.swing_pos.z)
    out = outcome_lib.record_tick(
        state.outcome, cmd,
        t_next=(state.tick + 1) * dt,
        code=outcome_lib.fall_check(com_pos, stance.pivot_xy, stance.swing_pos, robot),
        swing_z=stance.swing_pos.z,
        width=jnp.where(swing_grounded, jnp.abs(stance.pivot_xy.y - stance.swing_pos.y), 0.0),
        impulse=f * dt,
        params=params,
    )
    new = State(com_pos=com_pos, com_vel=com_vel, stance=stance, push_dir=push_dir,
                tick=state.tick + 1, outcome=out, plant=pstate)
    # after a fall the state is frozen (failure is data; no NaN from a diverging COM)
    new = vec.where(state.outcome.fell, state, new)
    new = new.replace(tick=state.tick + 1)
    trace = None
    if record:
        trace = Trace(t=state.tick * dt, com_pos=state.com_pos, com_vel=state.com_vel,
                      foot_pos=state.stance.feet().foot_pos, command=cmd, pivot=stance.pivot,
                      force=f, fell=new.outcome.fell)
    return new, trace


def rollout(params: Params, method: MethodLike, n_steps: int, record: bool = False,
            unroll: int = 1):
    """Run ``n_steps`` control ticks from :func:`init` with one ``lax.scan``.

    ``method``, ``n_steps``, ``record`` and ``unroll`` (ticks per loop iteration, a speed knob
    of ``lax.scan``: BENCHMARKS.md) are static. Returns (final State, Outcome with ``regained``
    set, Trace or None). Pure and un-jitted: callers jit (CONTRIBUTING.md).
    """

    def body(state, _):
        return step(params, state, method, record)

    state, trace = jax.lax.scan(body, init(params), None, length=n_steps, unroll=unroll)
    state, out = finish(params, state)
    return state, out, trace


def finish(params: Params, state: State):
    """The end of a rollout: the outcome's ``regained`` from the final state (the radius of
    the lateral oscillation, eq. (8), against the limit cycle's, eq. (9)). Returns (State with
    that outcome, Outcome)."""
    zeta0 = dynamics.zeta(params.robot.g, params.robot.z0)
    st = state.stance
    ref = oscillator.reference(Vec2.of(params.oscillator.com_ref), params.reference.recenter,
                               state.com_pos, 0.5 * (st.pivot_xy.y + st.swing_pos.y))
    out = outcome_lib.set_regained(state.outcome, state.com_pos, state.com_vel, ref.y,
                                   state.tick * params.dt, params, zeta0)
    return state.replace(outcome=out), out


def rollout_batch(params: Params, method: MethodLike, n_steps: int, record: bool = False):
    """:func:`rollout` of a batch: every leaf of ``params`` carries a leading batch axis
    (:func:`lipmjax.core.params.stack`). Returns (Outcome, Trace or None), batched: the mirror of
    :func:`lipmjax.backends.mjx.rollout_batch` (the final states are dropped). ``method``, ``n_steps``
    and ``record`` are static."""
    return jax.vmap(lambda p: rollout(p, method, n_steps, record)[1:])(params)


def rollout_methods(params: Params, methods: tuple, n_steps: int, record: bool = False):
    """:func:`rollout_batch` of each of ``methods`` (names, static) on the same batch, in one
    program (:func:`lipmjax.core.stepping.switch`, a method index per row): the mirror of
    :func:`lipmjax.backends.mjx.rollout_methods`. Returns (Outcome, Trace or None) with leading axes
    (method, row); row ``[k, i]`` is ``methods[k]``'s rollout of row ``i``, equal to that
    method's own program up to float rounding (tests/test_methods.py)."""

    def run(rows, index):
        return jax.vmap(lambda p, i: rollout(p, stepping.switch(methods, i), n_steps,
                                             record)[1:])(rows, index)

    return stepping.over_methods(run, params, methods)


ENGINES = ("xla", "triton")

# Scenarios per lax.map step of the XLA engine on CPU: a block's carried state (~30 values per
# scenario) then stays in the core's cache across the ticks. At 65,536 scenarios per device,
# block 2048-4096 ran 1.6-2x faster than one vmap over all of them (docs/performance.md).
# GPUs want the whole batch at once (None).
XLA_CPU_BLOCK = 4096


def default_block(engine: str, platform: str) -> int | None:
    """The engine's block size for a device platform ("cpu", "gpu", ...): scenarios per Triton
    program, or per ``lax.map`` step of the XLA engine (None: one vmap over the batch)."""
    if engine == "triton":

        return kernel.DEFAULT_BLOCK
    return XLA_CPU_BLOCK if platform == "cpu" else None


def map_blocks(fn, params, in_axes, block: int | None):
    """``fn(params)`` (a function of a batch returning batched leaves) over consecutive blocks
    of about ``block`` scenarios, one ``lax.map`` step each: ceil(n / block) blocks of equal
    size (from 256 on a multiple of 16, a SIMD width), padded by repeating the last scenario and
    then cut (fewer than 16 padded scenarios per block).
    ``block`` None, or a batch of at most ``block``: ``fn(params)``."""
    leaves, treedef = jax.tree_util.tree_flatten(params)
    axes = treedef.flatten_up_to(in_axes)  # type: ignore[attr-defined]  # (not in jax's stubs)
    batched = [leaf for leaf, a in zip(leaves, axes) if a == 0]
    if not batched:
        raise ValueError("map_blocks: no leaf is batched (in_axes has no 0)")
    n = batched[0].shape[0]
    if block is None or n <= block:
        return fn(params)
    n_blocks = -(-n // block)
    block = -(-n // n_blocks)
    if block >= 256:
        block = -(-block // 16) * 16
    pad = n_blocks * block - n

    def split(leaf):
        leaf = jnp.pad(leaf, [(0, pad)] + [(0, 0)] * (leaf.ndim - 1), mode="edge")
        return leaf.reshape((n_blocks, block) + leaf.shape[1:])

    def one_block(cols):
        it = iter(cols)
        full = [next(it) if a == 0 else leaf for leaf, a in zip(leaves, axes)]
        return fn(jax.tree_util.tree_unflatten(treedef, full))

    out = jax.lax.map(one_block, [split(leaf) for leaf in batched])
    return jax.tree_util.tree_map(lambda o: o.reshape((n_blocks * block,) + o.shape[2:])[:n], out)


@pytree_dataclass
class Prefix(Struct):
    """The ticks that every scenario of a batch shares (:func:`shared_prefix`).

    Attributes:
      state: the :class:`State` after ``ticks`` ticks of the batch's first scenario, unbatched.
      ticks: () int32, the number of shared ticks (0: nothing shared).
    """

    state: State
    ticks: jnp.ndarray


# Scenarios that run the shared prefix (:func:`shared_prefix`): a SIMD width of float32
PREFIX_ROWS = 16


def _bits(leaf):
    """A leaf's bit pattern (so that -0.0 and 0.0 differ and NaN equals itself)."""
    leaf = jnp.asarray(leaf)
    if jnp.issubdtype(leaf.dtype, jnp.floating):
        return jax.lax.bitcast_convert_type(leaf, jnp.dtype(f"int{leaf.dtype.itemsize * 8}"))
    return leaf


def _vmapped_tick(in_axes, method: MethodLike):
    """:func:`step` (no trace) vmapped over a batch of params (``in_axes``) and of states."""
    return jax.vmap(lambda p, s: step(p, s, method)[0], in_axes=(in_axes, 0))


def shared_prefix(params: Params, in_axes, method: MethodLike, n_steps: int) -> Prefix:
    """The unpushed ticks of a batch, run once for all of its scenarios.

    A push acts from the tick that holds its onset: before it, its force is exactly zero and
    its direction is only held (:func:`lipmjax.core.push.tick_push`), and nothing else in a
    tick reads ``params.push``. Scenarios whose other parameters are equal bit for bit
    therefore run the same ticks 0 .. k - 1, where k is the batch's earliest onset tick, and
    so reach the same state (the sweep's pushes, which differ only in the push, spend a
    settling time and a phase of the gait there: a third of the default sweep's ticks). This
    runs those ticks once, on the batch's first ``PREFIX_ROWS`` scenarios vmapped as the batch
    is, and keeps the first one's state; :func:`_scan_vmapped` starts every scenario from that
    state at tick k, each with its own push direction. The same operations in the same vector
    code give the same bits (tests/test_kernel.py). A batch whose scenarios differ elsewhere (a
    jittered initial state, a swept gain) shares nothing: ``ticks`` 0."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(params)
    axes = treedef.flatten_up_to(in_axes)  # type: ignore[attr-defined]  # (not in jax's stubs)
    same = jnp.array(True)
    for (path, leaf), axis in zip(flat, axes):
        under_push = getattr(path[0], "name", None) == "push"
        if axis == 0 and not under_push:
            bits = _bits(leaf)
            same = same & jnp.all(bits == bits[:1])
    # the first SIMD-width of scenarios, vmapped as in the batch: XLA CPU's scalar code for
    # one scenario rounds transcendentals differently from its vector loops
    rows = jax.tree_util.tree_map(lambda a, leaf: leaf if a is None else leaf[:PREFIX_ROWS],
                                  in_axes, params, is_leaf=lambda x: x is None)
    onset_tick = jnp.floor(push.in_ticks(params.push.onset, params.dt))
    k = jnp.clip(jnp.min(onset_tick), 0, n_steps)
    k = jnp.where(same & jnp.isfinite(k), k, 0).astype(jnp.int32)
    tick = _vmapped_tick(in_axes, method)
    state = jax.lax.fori_loop(0, k, lambda _, s: tick(rows, s),
                              jax.vmap(init, in_axes=(in_axes,))(rows))
    return Prefix(state=jax.tree_util.tree_map(lambda x: x[0], state), ticks=k)


def _scan_vmapped(params: Params, in_axes, method: MethodLike, n_steps: int,
                  prefix: Prefix | None = None):
    """``vmap(rollout)`` without a trace, as one scan over a vmapped :func:`step`: the same
    operations, traced faster (vmapping a scan batches its body again until the batching of
    the carry is settled). With a :func:`shared_prefix` every scenario starts from its state
    at its tick, with its own push direction, and runs the remaining ticks. Returns (final
    State, Outcome), batched."""
    state = jax.vmap(init, in_axes=(in_axes,))(params)
    tick = _vmapped_tick(in_axes, method)
    if prefix is None:
        state, _ = jax.lax.scan(lambda s, _: (tick(params, s), None), state, None,
                                length=n_steps)
    else:
        shared = prefix.state.replace(push_dir=state.push_dir, tick=state.tick + prefix.ticks)
        state = vec.where(prefix.ticks > 0, shared, state)
        state = jax.lax.fori_loop(prefix.ticks, n_steps, lambda _, s: tick(params, s), state)
    return jax.vmap(finish, in_axes=(in_axes, 0))(params, state)


def batched_rollout(params: Params, in_axes, method: MethodLike, n_steps: int,
                    engine: str = "xla", interpret: bool = False, block: int | str | None = "auto",
                    num_warps: int | None = None, final_state: bool = True,
                    share_prefix: bool | str = "auto"):
    """:func:`rollout` of every scenario of ``params`` (batched where ``in_axes`` is 0, as for
    ``jax.vmap``), without a trace. Returns (final State, Outcome), batched.

    ``engine``: ``"xla"`` is ``vmap(rollout)`` (as a ``lax.scan`` of a vmapped tick; any
    backend), over blocks of ``block`` scenarios one after the other (:func:`map_blocks`;
    cache-sized on CPU);
    ``"triton"`` runs the same :func:`step` for all ticks in one GPU kernel
    (:mod:`lipmjax.backends.kernel`; CUDA only, or Pallas' interpret mode on CPU with ``interpret``),
    ``block`` scenarios and ``num_warps`` warps per program. ``block="auto"``:
    :func:`default_block` for JAX's default backend (pass it explicitly when the devices differ).
    Both engines give the same labels; floats may differ in the last bits (operation order).
    Static: everything but params. Under ``jit`` on several devices call it inside
    ``jax.shard_map`` (per device), as the sweep runner does. ``final_state=False`` returns
    (None, Outcome): the XLA engine's blocks then return only the outcome (the sweep's chunk,
    which needs nothing else; docs/performance.md). ``share_prefix`` (XLA engine): the ticks
    before the batch's earliest push onset run once for all scenarios that differ only in
    their push (:func:`shared_prefix`; the same bits). ``"auto"``: on CPU only (measured
    there, docs/performance.md; on GPUs the loop's data-dependent trip count would read its
    condition back every tick, unmeasured).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if block == "auto":
        block = default_block(engine, jax.default_backend())
    assert not isinstance(block, str), block
    if engine == "xla":
        if share_prefix == "auto":
            share_prefix = jax.default_backend() == "cpu"
        prefix = shared_prefix(params, in_axes, method, n_steps) if share_prefix else None

        def run(p):
            return _scan_vmapped(p, in_axes, method, n_steps, prefix)

        if not final_state:
            return None, map_blocks(lambda p: run(p)[1], params, in_axes, block)
        return map_blocks(run, params, in_axes, block)

    state0 = jax.vmap(init, in_axes=(in_axes,))(params)
    final = kernel.scan_blocks(lambda p, s: step(p, s, method)[0], params, in_axes, state0,
                               n_steps, interpret=interpret, block=block or kernel.DEFAULT_BLOCK,
                               num_warps=num_warps or kernel.DEFAULT_WARPS)
    state, out = jax.vmap(finish, in_axes=(in_axes, 0))(params, final)
    return (state if final_state else None), out
